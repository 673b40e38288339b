"""The path preview of the MPC: the guidance rolled forward on a kinematic model, in one compiled call.

:meth:`uav_jsbsim.guidance.pipeline.FormationGuidance.preview_rates` describes
the method; :func:`preview_kernel` is its roll-out (prediction model
:func:`kinematic_step_kernel`, the laws of :func:`~uav_jsbsim.guidance.evaluate.evaluate_kernel`
on a grid of times and at every predicted waypoint switch, linear interpolation
between them) on copies of the guidance's state, which it never writes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uav_jsbsim.guidance.evaluate import (
    GuidanceConstants,
    GuidanceState,
    constants_of,
    evaluate_kernel,
    state_of,
)
from uav_jsbsim.guidance.waypoints import WaypointState, advance_waypoints
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.frames import velocity_ned_row

__all__ = [
    "PreviewGrid",
    "kinematic_step_kernel",
    "preview_entry",
    "preview_interpolate_kernel",
    "preview_kernel",
    "step_preview_entry",
]


class PreviewGrid(NamedTuple):
    """The preview's time grid."""

    n_steps: int  # number of future samples H
    ts_s: float  # their spacing (the MPC's prediction step)
    step_s: float  # spacing of the law evaluations of the roll-out


@kernel
def euler_rates(p: float, q: float, r: float, phi: float, theta: float) -> tuple[float, float, float]:
    """Rigid-body Euler kinematics: ``phi_dot = p + (q sin phi + r cos phi) tan theta``,
    ``theta_dot = q cos phi - r sin phi``, ``psi_dot = (q sin phi + r cos phi) / cos theta``
    (Beard & McLain 2012, eq. 3.3); cos theta kept off zero (the Euler singularity)."""
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < 1e-6:
        ct = math.copysign(1e-6, ct)
    qr = q * sf + r * cf
    return p + qr * math.sin(theta) / ct, q * cf - r * sf, qr / ct


@kernel
def kinematic_step_kernel(x0: np.ndarray, rates: np.ndarray, dt_s: float, x1: np.ndarray) -> None:
    """The prediction model into ``x1`` (N, 12): body rates held at ``rates`` (N, 3), airspeed, alpha and
    beta held, still air; Heun's method on the Euler angles, the trapezoidal rule on the position."""
    half = 0.5 * dt_s
    for i in range(x0.shape[0]):
        for j in range(12):
            x1[i, j] = x0[i, j]
        p, q, r = rates[i, 0], rates[i, 1], rates[i, 2]
        x1[i, 9], x1[i, 10], x1[i, 11] = p, q, r
        phi0, th0, psi0 = x0[i, 6], x0[i, 7], x0[i, 8]
        a1, b1, c1 = euler_rates(p, q, r, phi0, th0)
        a2, b2, c2 = euler_rates(p, q, r, phi0 + dt_s * a1, th0 + dt_s * b1)
        phi, th, psi = phi0 + half * (a1 + a2), th0 + half * (b1 + b2), psi0 + half * (c1 + c2)
        x1[i, 6], x1[i, 7], x1[i, 8] = phi, th, psi
        vt, a, b = x0[i, 3], x0[i, 4], x0[i, 5]
        n0, e0, d0 = velocity_ned_row(vt, a, b, phi0, th0, psi0)
        n1, e1, d1 = velocity_ned_row(vt, a, b, phi, th, psi)
        x1[i, 0] = x0[i, 0] + half * (n0 + n1)
        x1[i, 1] = x0[i, 1] + half * (e0 + e1)
        x1[i, 2] = x0[i, 2] + half * (d0 + d1)


@kernel
def preview_interpolate_kernel(
    times: np.ndarray, samples: np.ndarray, tau: np.ndarray, out: np.ndarray
) -> None:
    """Linear interpolation of ``samples`` (S, N, 3) at ``times`` (S,) onto ``tau`` (H,): ``out`` (N, H, 3).

    At a switch (two samples at one time) the later one holds from that time on;
    outside ``times`` the end samples hold.
    """
    s = times.shape[0]
    for j in range(tau.shape[0]):
        hi = 0
        while hi < s and times[hi] <= tau[j]:
            hi += 1
        hi = min(max(hi, 1), s - 1)
        lo = hi - 1
        span = times[hi] - times[lo]
        w = min(max((tau[j] - times[lo]) / span, 0.0), 1.0) if span > 0.0 else 1.0
        for i in range(samples.shape[1]):
            for c in range(3):
                out[i, j, c] = samples[lo, i, c] * (1.0 - w) + samples[hi, i, c] * w


@kernel
def _copy_state(src: WaypointState) -> WaypointState:
    return WaypointState(
        src.index.copy(),
        src.reached_time_s.copy(),
        src.miss_distance_m.copy(),
        src.closest_time_s.copy(),
        src.leg_start.copy(),
        src.last_dir.copy(),
    )


@kernel
def _put_back(dst: WaypointState, src: WaypointState) -> None:
    """``dst``'s arrays overwritten by ``src``'s (element loops: numba compiles them fast)."""
    for i in range(dst.index.shape[0]):
        dst.index[i] = src.index[i]
        for c in range(3):
            dst.leg_start[i, c] = src.leg_start[i, c]
            dst.last_dir[i, c] = src.last_dir[i, c]
        for c in range(dst.reached_time_s.shape[1]):
            dst.reached_time_s[i, c] = src.reached_time_s[i, c]
            dst.miss_distance_m[i, c] = src.miss_distance_m[i, c]
            dst.closest_time_s[i, c] = src.closest_time_s[i, c]


@kernel
def _switched(
    t_s: float,
    x_c: np.ndarray,
    rates: np.ndarray,
    dt_s: float,
    st: GuidanceState,
    snap: WaypointState,
    k: GuidanceConstants,
) -> bool:
    """Does a member's waypoint switch by ``t_s``, flying ``dt_s`` from ``x_c``? (from ``snap``)."""
    _put_back(st.waypoints, snap)
    x_n = np.empty_like(x_c)
    kinematic_step_kernel(x_c, rates, dt_s, x_n)
    advance_waypoints(t_s, x_n[:, 0:3].copy(), st.prev_pos_ned_m, st.t_prev_s, k.waypoints, st.waypoints)
    for i in range(snap.index.shape[0]):
        if st.waypoints.index[i] != snap.index[i]:
            return True
    return False


@kernel
def _next_time(
    t_c: float,
    t_next: float,
    x_c: np.ndarray,
    rates: np.ndarray,
    st: GuidanceState,
    k: GuidanceConstants,
    tol_s: float,
) -> tuple[float, bool]:
    """The next evaluation time: ``t_next``, or the earliest waypoint switch before it (to ``tol_s``)."""
    snap = _copy_state(st.waypoints)
    switched = _switched(t_next, x_c, rates, t_next - t_c, st, snap, k)
    lo, hi = t_c, t_next
    while switched and hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        if _switched(mid, x_c, rates, mid - t_c, st, snap, k):
            hi = mid
        else:
            lo = mid
    _put_back(st.waypoints, snap)
    return hi, switched


@kernel
def _samples_array(times: list, samples: list, n: int) -> tuple[np.ndarray, np.ndarray]:
    times_a = np.empty(len(times))
    samples_a = np.empty((len(times), n, 3))
    for j in range(len(times)):
        times_a[j] = times[j]
        for i in range(n):
            for c in range(3):
                samples_a[j, i, c] = samples[j][i, c]
    return times_a, samples_a


@kernel(inline=True)  # glue between the entry and the laws: see kernels.kernel
def preview_kernel(
    t_s: float,
    x: np.ndarray,
    rates0: np.ndarray,
    grid: PreviewGrid,
    st_in: GuidanceState,
    k: GuidanceConstants,
    last_t_s: float,
) -> np.ndarray:
    """The preview after its first column ``rates0`` (N, 3): (N, H + 1, 3) body-rate commands (rad/s).

    ``st_in`` is the state after the evaluation at ``(t_s, x)``; it is copied, not written.
    ``last_t_s`` is the time of the last altitude-hold update (NaN: none).
    """
    n = x.shape[0]
    st = GuidanceState(
        _copy_state(st_in.waypoints),
        st_in.prev_pos_ned_m.copy(),
        st_in.t_prev_s,
        st_in.integral_m_s.copy(),
        st_in.airspeed_m_s,
    )
    still = np.empty((0, 3))
    no_diagnostics = n < 0  # a run-time False: a literal would compile evaluate_kernel twice
    times, samples = [t_s], [rates0.copy()]
    rates, t_c, x_c, x_n = rates0.copy(), t_s, x.copy(), np.empty_like(x)
    t_end = t_s + grid.n_steps * grid.ts_s
    t_next = (math.floor(t_c / grid.step_s + 0.25) + 1) * grid.step_s  # a grid of absolute times
    while t_c < t_end - 1e-12:
        t_n, switched = _next_time(t_c, t_next, x_c, rates, st, k, grid.ts_s)
        kinematic_step_kernel(x_c, rates, t_n - t_c, x_n)
        if switched:  # the command holds up to the switch, then steps
            times.append(t_n)
            samples.append(rates.copy())
        dt_alt = 0.0 if math.isnan(last_t_s) else max(t_n - last_t_s, 0.0)
        pos, _, integral, _, form = evaluate_kernel(t_n, x_n, still, dt_alt, st, k, no_diagnostics)
        st = GuidanceState(st.waypoints, pos, t_n, integral, st.airspeed_m_s)
        last_t_s = t_n
        rates = form[3]
        times.append(t_n)
        samples.append(rates.copy())
        if t_n >= t_next - 1e-12:
            t_next += grid.step_s
        t_c = t_n
        x_c = x_n.copy()
    if len(times) == 1:  # no roll-out (H = 0): the first command holds
        times.append(t_s)
        samples.append(rates0.copy())
    times_a, samples_a = _samples_array(times, samples, n)
    tau = np.empty(grid.n_steps + 1)  # t_s + ts_s j, j = 0 .. H (a loop compiles less than np.arange)
    for j in range(grid.n_steps + 1):
        tau[j] = t_s + grid.ts_s * j
    out = np.empty((n, grid.n_steps + 1, 3))
    preview_interpolate_kernel(times_a, samples_a, tau, out)
    return out


@kernel
def preview_entry(
    t_s: float, x: np.ndarray, rates0: np.ndarray, grid: tuple, st: tuple, k: tuple, last_t_s: float
) -> np.ndarray:
    """:func:`preview_kernel` with the records as plain tuples (the call from Python; see
    :func:`~uav_jsbsim.guidance.evaluate.as_plain`)."""
    return preview_kernel(t_s, x, rates0, PreviewGrid(*grid), state_of(st), constants_of(k), last_t_s)


@kernel
def step_preview_entry(
    t_s: float,
    x: np.ndarray,
    wind: np.ndarray,
    dt_alt_s: float,
    st: tuple,
    k: tuple,
    full: bool,
    grid: tuple,
):
    """One evaluation of the laws at ``(t_s, x)`` and the preview that follows it, in one call.

    Returns :func:`~uav_jsbsim.guidance.evaluate.evaluate_kernel`'s buffers and then the preview
    (N, H + 1, 3): the numbers of ``evaluate_entry`` followed by :func:`preview_entry` from the state
    it leaves. One entry instead of two: an entry's machine code holds every law below it, so two
    entries over the same laws compiled them twice (the guidance compiled in 47 CPU s, one entry in 40).
    """
    s, c = state_of(st), constants_of(k)
    pos, targets, integral, los, form = evaluate_kernel(t_s, x, wind, dt_alt_s, s, c, full)
    after = GuidanceState(s.waypoints, pos, t_s, integral, s.airspeed_m_s)
    preview = preview_kernel(t_s, x, form[3], PreviewGrid(*grid), after, c, t_s)
    return pos, targets, integral, los, form, preview
