"""One compiled call per guidance evaluation (see :mod:`uav_jsbsim._jit`).

:meth:`uav_jsbsim.guidance.pipeline.FormationGuidance._evaluate` chains six
laws (waypoint switching, the followers' lookahead targets, the altitude hold,
LOS, the formation and obstacle laws, the coordinated body rates). Each has its
own kernel and wrapper; called one by one, the wrappers' argument checks and
conversions cost more than the kernels. Here the chain is one kernel,
:func:`_evaluate_kernel`, which calls the same kernels in the same order on
arguments prepared once per mission (:class:`CompiledEvaluation`), so the
results are those of the chain of wrappers, bit for bit
(``tests/test_jit_evaluate.py`` compares both over whole missions).

The guidance uses it when every law of the mission is served by its kernel
(:meth:`CompiledEvaluation.build` returns None otherwise, and the laws run one by one).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import _jit_state
from .._jit import kernel
from .._jit_state import _velocity_row
from . import _jit_formation as jf
from . import _jit_los as jl
from . import _jit_preview, _jit_slots
from . import _jit_waypoints as jw
from ._jit_preview import kinematic_step_kernel, preview_interpolate_kernel
from ._jit_slots import FRAME_CODES, apply_lookahead_kernel
from .los import LOSCommand

__all__ = ["DEPENDENCIES", "DEPENDENCY_SHA256", "CompiledEvaluation", "preview_rates"]

#: the modules whose kernels :func:`_evaluate_kernel` compiles in
DEPENDENCIES = (_jit_state, jf, jl, _jit_preview, _jit_slots, jw)

#: digest of the kernels' modules this one compiles in (numba's cache only watches this file: a change
#: there must change this constant, which tests/test_jit_evaluate.py checks, so that the cache is rebuilt)
DEPENDENCY_SHA256 = "591b8c6f8407d2a9"

_EMPTY_1 = np.empty(0)  # "absent" arguments (numba freezes global arrays: used outside kernels only)
_EMPTY_3 = np.empty((0, 3))


@kernel
def _evaluate_kernel(
    t_s: float,
    x: np.ndarray,
    pos: np.ndarray,
    prev: np.ndarray,
    t_prev: float,
    wps: np.ndarray,
    counts: np.ndarray,
    index: np.ndarray,
    reached: np.ndarray,
    miss: np.ndarray,
    closest: np.ndarray,
    leg_start: np.ndarray,
    last_dir: np.ndarray,
    wp_radius_m: float,
    wp_rule: int,
    wp_lookahead_m: float,
    lookahead_on: bool,
    slots: np.ndarray,
    has_slots: int,
    leader: np.ndarray,
    follower: np.ndarray,
    root: np.ndarray,
    exempt: np.ndarray,
    depth_order: np.ndarray,
    frame: int,
    slot_lookahead_m: float,
    altitude_on: bool,
    dt_altitude_s: float,
    integral: np.ndarray,
    kp_alt: float,
    ki_alt: float,
    max_climb: float,
    wind: np.ndarray,
    airspeed: np.ndarray,
    los_prm: np.ndarray,
    full: bool,
    centres: np.ndarray,
    radius: np.ndarray,
    fpar: np.ndarray,
    ipar: np.ndarray,
):
    """The laws of one evaluation; ``wind`` with 0 rows: still air (or heading tracking)."""
    n = x.shape[0]
    v_air = np.empty((n, 3))
    for i in range(n):  # velocity_ned_m_s: once per evaluation, every law reads it
        v_air[i, 0], v_air[i, 1], v_air[i, 2] = _velocity_row(
            x[i, 3], x[i, 4], x[i, 5], x[i, 6], x[i, 7], x[i, 8]
        )
    targets = jw._update_kernel(
        t_s, pos, prev, t_prev, wps, counts, index, reached, miss, closest, leg_start, last_dir,
        wp_radius_m, wp_rule, wp_lookahead_m,
    )  # fmt: skip
    use_ground = wind.shape[0] == n
    v_ground = np.empty((0, 3))
    axis = np.empty(0)
    if use_ground:  # the ground velocity and course the laws steer in wind
        v_ground = np.empty((n, 3))
        axis = np.empty(n)
        for i in range(n):
            for c in range(3):
                v_ground[i, c] = v_air[i, c] + wind[i, c]
            axis[i] = math.atan2(v_ground[i, 1], v_ground[i, 0])
    if lookahead_on:
        apply_lookahead_kernel(x, slots, leader, follower, axis, use_ground, frame, slot_lookahead_m, targets)
    new_integral = integral
    gamma_cmd = np.empty(0)
    if altitude_on:
        z = np.empty(n)
        z_ref = np.empty(n)
        for i in range(n):
            z[i] = x[i, 2]
            z_ref[i] = targets[i, 2]
        new_integral, gamma_cmd = jl._altitude_hold_kernel(
            dt_altitude_s, z, z_ref, integral, kp_alt, ki_alt, max_climb
        )
    vectors, scalars, valid = jl._los_kernel(x, targets, v_air, v_ground, gamma_cmd, airspeed, los_prm, full)
    coordinated = los_prm[jl._COORDINATED] != 0.0
    los_rates = np.zeros((1, 3)) if coordinated else vectors[jl._RATES]
    v_ned = v_ground if use_ground else v_air
    fout, iout, bout, rates = jf._formation_kernel(
        x, v_ned, 1 if use_ground else 0, scalars[jl._PSI_DOT], scalars[jl._GAMMA_DOT], scalars[jl._CHI_ERR],
        scalars[jl._AIRSPEED], los_rates, slots, has_slots, centres, radius, leader, follower, root, exempt,
        depth_order, fpar, ipar,
    )  # fmt: skip
    if coordinated:
        rates, phi_cmd = jl._coordinated_kernel(x, fout[jf._PSI_DOT], fout[jf._GAMMA_DOT], v_air, los_prm)
    else:
        phi_cmd = np.full(n, np.nan)
    return targets, new_integral, gamma_cmd, vectors, scalars, valid, fout, iout, bout, rates, phi_cmd


class CompiledEvaluation:
    """A :class:`~uav_jsbsim.guidance.pipeline.FormationGuidance`'s evaluation on :func:`_evaluate_kernel`.

    Holds the mission's constant arguments (leader tree, slots, obstacles,
    parameter vectors); the waypoint manager, the altitude integrators and the
    latched airspeed stay the guidance's own state, read and written as its
    laws do.
    """

    def __init__(self, guidance: Any, tree_arrays: tuple, slots: np.ndarray, has_slots: int) -> None:
        g = guidance
        self.guidance = g
        self.n = g.n_members
        fp, lp = g.formation_params, g.los_params
        self.leader, self.follower, self.root, self.exempt, self.depth_order, self.any_follower = tree_arrays
        self.slots, self.has_slots = slots, has_slots
        self.lookahead_on = bool(
            fp.follower_correction == "waypoint" and g.slots_m is not None and g.tree.has_followers
        )
        self.frame = FRAME_CODES[fp.slot_frame]
        self.slot_lookahead_m = float(fp.slot_lookahead_m)
        self.altitude_on = bool(lp.altitude_hold)
        self.kp_alt, self.ki_alt = float(lp.kp_alt_rad_m), float(lp.ki_alt_rad_m_s)
        self.max_climb = float(lp.max_climb_rad)
        self.course = lp.track == "course"
        self._manager_key: tuple | None = None
        self.los_prm = jl._param_vector(lp)
        self.fpar, self.ipar = jf._encode_params(fp, lp)
        if g.obstacles_ned_m is not None and g.obstacles_ned_m.size > 0:
            self.centres = np.ascontiguousarray(g.obstacles_ned_m, dtype=np.float64)
            self.radius = jf._radii(g.obstacle_radius_m, self.centres.shape[0])
        else:
            self.centres, self.radius = jf._EMPTY_CENTRES, jf._EMPTY_RADIUS

    def _manager_ok(self, mgr: Any) -> bool:
        """:func:`~uav_jsbsim.guidance._jit_waypoints.supported`, checked again only when the manager's
        arrays were replaced (the kernels update them in place; ``reset``/``restore`` replace them)."""
        key = (
            id(mgr.index), id(mgr.reached_time_s), id(mgr.miss_distance_m), id(mgr.closest_time_s),
            id(mgr._leg_start), id(mgr._last_dir), id(mgr.waypoints_ned_m), id(mgr.counts),
        )  # fmt: skip
        prev = mgr._prev_pos
        if key == self._manager_key and (prev is None or (type(prev) is np.ndarray and prev.flags.carray)):
            return True
        ok = jw.supported(mgr)
        self._manager_key = key if ok else None
        return ok

    @classmethod
    def build(cls, guidance: Any) -> CompiledEvaluation | None:
        """The compiled evaluation of ``guidance``, or None when a law of it is not served by a kernel."""
        g = guidance
        n = g.n_members
        fp = g.formation_params
        if n > jf.MAX_MEMBERS or fp.slot_frame not in FRAME_CODES:
            return None
        tree_arrays = jf._tree_arrays(g.tree, n, True)
        if tree_arrays is None:
            return None
        if g.slots_m is None:
            if tree_arrays[5]:
                return None  # followers without offsets: the numpy code reports it
            slots, has_slots = jf._zeros_slots(n), 0
        else:
            slots, has_slots = np.ascontiguousarray(g.slots_m, dtype=np.float64), 1
        return cls(g, tree_arrays, slots, has_slots)

    def evaluate(
        self, t_s: float, x: np.ndarray, wind_ned_m_s: np.ndarray | None, diagnostics: bool
    ) -> tuple | None:
        """``FormationGuidance._evaluate`` (target, LOS command, formation output), or None if not served.

        ``x`` (N, 12) float64 states; the guidance's state advances as its laws advance it.
        """
        g = self.guidance
        mgr = g.waypoints
        if not (isinstance(t_s, float | int) and self._manager_ok(mgr)):
            return None
        if x.dtype != np.float64 or not x.flags.c_contiguous:
            x = np.ascontiguousarray(x, dtype=np.float64)
        wind = _EMPTY_3
        if wind_ned_m_s is not None and self.course:
            wind = jl._rows3(wind_ned_m_s, self.n, summed=False)
            if wind is None:
                return None
        if g.airspeed_m_s is None:
            g.airspeed_m_s = x[:, 3].copy()
        airspeed = jl._vector(g.airspeed_m_s, self.n)
        t = float(t_s)
        dt_alt = 0.0 if g._last_t is None else max(t - g._last_t, 0.0)
        hold = g.altitude_hold
        integral = hold.integral_m_s
        if self.altitude_on and not (
            type(integral) is np.ndarray and integral.dtype == np.float64 and integral.shape == (self.n,)
        ):
            return None
        # the waypoint manager's update, as its wrapper does it (the kernel advances its arrays in place)
        pos = np.array(x[:, 0:3], dtype=np.float64, order="C")  # a copy: kept as the previous position
        first = mgr._prev_pos is None
        if first:
            mgr._leg_start = pos.copy()
            prev, t_prev = pos, t
        else:
            prev, t_prev = mgr._prev_pos, float(mgr._prev_t)
        out = _evaluate_kernel(
            t, x, pos, prev, t_prev, mgr.waypoints_ned_m, mgr.counts, mgr.index, mgr.reached_time_s,
            mgr.miss_distance_m, mgr.closest_time_s, mgr._leg_start, mgr._last_dir,
            float(mgr.acceptance_radius_m), jw.SWITCHING_CODES[mgr.switching], float(mgr.lookahead_m),
            self.lookahead_on, self.slots, self.has_slots, self.leader, self.follower, self.root, self.exempt,
            self.depth_order, self.frame, self.slot_lookahead_m, self.altitude_on, dt_alt,
            integral if self.altitude_on else _EMPTY_1, self.kp_alt, self.ki_alt, self.max_climb, wind,
            airspeed, self.los_prm, bool(diagnostics), self.centres, self.radius, self.fpar, self.ipar,
        )  # fmt: skip
        targets, new_integral, _, vectors, scalars, valid, fout, iout, bout, rates, phi_cmd = out
        mgr._prev_pos = pos
        mgr._prev_t = t
        if self.altitude_on:
            hold.integral_m_s = new_integral
        g._last_t = t
        no_rates = bool(self.los_prm[jl._COORDINATED] != 0.0) and not diagnostics
        los = LOSCommand(*jl.los_fields(vectors, scalars, valid, no_rates))
        form = jf.formation_output(fout, iout, bout, rates, phi_cmd, diagnostics)
        return targets, los, form


# --- the path preview ------------------------------------------------------------------------------


@kernel
def _put_back(
    index, reached, miss, closest, leg_start, last_dir, s_index, s_reached, s_miss, s_closest, s_leg, s_dir
):
    """WaypointManager.restore on the working copies.

    Element loops, not ``a[:] = b``: numba compiles a broadcasting assignment with its shape-error
    message (string formatting), seconds of the first run's compile for six copies.
    """
    for i in range(index.shape[0]):
        index[i] = s_index[i]
        _copy_row(reached, s_reached, i)
        _copy_row(miss, s_miss, i)
        _copy_row(closest, s_closest, i)
        _copy_row(leg_start, s_leg, i)
        _copy_row(last_dir, s_dir, i)


@kernel
def _copy_row(dst: np.ndarray, src: np.ndarray, i: int) -> None:
    """``dst[i] = src[i]`` of two arrays of the same shape, as an element loop."""
    for c in range(dst.shape[1]):
        dst[i, c] = src[i, c]


@kernel
def _preview_kernel(
    t_s: float,
    x: np.ndarray,
    rates0: np.ndarray,
    n_steps: int,
    ts_s: float,
    step_s: float,
    index_in: np.ndarray,
    reached_in: np.ndarray,
    miss_in: np.ndarray,
    closest_in: np.ndarray,
    leg_start_in: np.ndarray,
    last_dir_in: np.ndarray,
    prev_in: np.ndarray,
    t_prev_in: float,
    integral_in: np.ndarray,
    has_last_t: bool,
    last_t_in: float,
    wps: np.ndarray,
    counts: np.ndarray,
    wp_radius_m: float,
    wp_rule: int,
    wp_lookahead_m: float,
    lookahead_on: bool,
    slots: np.ndarray,
    has_slots: int,
    leader: np.ndarray,
    follower: np.ndarray,
    root: np.ndarray,
    exempt: np.ndarray,
    depth_order: np.ndarray,
    frame: int,
    slot_lookahead_m: float,
    altitude_on: bool,
    kp_alt: float,
    ki_alt: float,
    max_climb: float,
    airspeed: np.ndarray,
    los_prm: np.ndarray,
    centres: np.ndarray,
    radius: np.ndarray,
    fpar: np.ndarray,
    ipar: np.ndarray,
) -> np.ndarray:
    """``FormationGuidance.preview_rates`` after its first column ``rates0``, on copies of the state.

    The roll-out, the waypoint-switch bisection and the interpolation of the numpy method, step for
    step; the guidance's own state (the ``*_in`` arrays) is read, never written, as the method
    restores it when it returns.
    """
    n = x.shape[0]
    # working copies of the state (the method's _save_state / _restore_state around the roll-out)
    index, reached, miss, closest = index_in.copy(), reached_in.copy(), miss_in.copy(), closest_in.copy()
    leg_start, last_dir, prev = leg_start_in.copy(), last_dir_in.copy(), prev_in.copy()
    t_prev = t_prev_in
    integral = integral_in.copy()
    last_t = last_t_in
    has_t = has_last_t
    still = np.empty((0, 3))
    # A run-time False: a literal False would compile _evaluate_kernel a second time, for Literal[bool].
    no_diagnostics = n < 0
    t_end = t_s + n_steps * ts_s
    times = [t_s]
    samples = [rates0.copy()]
    rates = rates0.copy()
    t_c = t_s
    x_c = x.copy()
    x_n = np.empty_like(x)
    t_next = (math.floor(t_c / step_s + 0.25) + 1) * step_s
    while t_c < t_end - 1e-12:
        # snapshot
        s_index, s_reached, s_miss, s_closest = index.copy(), reached.copy(), miss.copy(), closest.copy()
        s_leg, s_dir, s_prev, s_t_prev = leg_start.copy(), last_dir.copy(), prev.copy(), t_prev
        kinematic_step_kernel(x_c, rates, t_next - t_c, x_n)
        pos = x_n[:, 0:3].copy()  # kept as the previous position: a copy
        jw._update_kernel(
            t_next, pos, prev, t_prev, wps, counts, index, reached, miss, closest, leg_start, last_dir,
            wp_radius_m, wp_rule, wp_lookahead_m,
        )  # fmt: skip
        prev, t_prev = pos, t_next
        t_n = t_next
        switched = False
        for i in range(n):
            if index[i] != s_index[i]:
                switched = True
        if switched:  # the earliest switch in (t_c, t_next], by bisection to ts_s (_switch_time)
            lo, hi = t_c, t_next
            x_mid = np.empty_like(x)
            while hi - lo > ts_s:
                mid = 0.5 * (lo + hi)
                _put_back(
                    index, reached, miss, closest, leg_start, last_dir, s_index, s_reached, s_miss, s_closest,
                    s_leg, s_dir,
                )  # fmt: skip
                kinematic_step_kernel(x_c, rates, mid - t_c, x_mid)
                pos_mid = x_mid[:, 0:3].copy()
                jw._update_kernel(
                    mid, pos_mid, s_prev, s_t_prev, wps, counts, index, reached, miss, closest, leg_start,
                    last_dir, wp_radius_m, wp_rule, wp_lookahead_m,
                )  # fmt: skip
                moved = False
                for i in range(n):
                    if index[i] != s_index[i]:
                        moved = True
                if moved:
                    hi = mid
                else:
                    lo = mid
            t_n = hi
            kinematic_step_kernel(x_c, rates, t_n - t_c, x_n)
            times.append(t_n)  # the command holds up to the switch, then steps
            samples.append(rates.copy())
        # restore the snapshot, then the laws at (t_n, x_n) advance the state
        _put_back(
            index,
            reached,
            miss,
            closest,
            leg_start,
            last_dir,
            s_index,
            s_reached,
            s_miss,
            s_closest,
            s_leg,
            s_dir,
        )
        prev, t_prev = s_prev, s_t_prev
        dt_alt = 0.0 if not has_t else max(t_n - last_t, 0.0)
        pos_n = x_n[:, 0:3].copy()
        out = _evaluate_kernel(
            t_n, x_n, pos_n, prev, t_prev, wps, counts, index, reached, miss, closest, leg_start, last_dir,
            wp_radius_m, wp_rule, wp_lookahead_m, lookahead_on, slots, has_slots, leader, follower, root,
            exempt, depth_order, frame, slot_lookahead_m, altitude_on, dt_alt, integral, kp_alt, ki_alt,
            max_climb, still, airspeed, los_prm, no_diagnostics, centres, radius, fpar, ipar,
        )  # fmt: skip
        prev, t_prev = pos_n, t_n
        integral = out[1]
        last_t, has_t = t_n, True
        rates = out[9].copy()
        times.append(t_n)
        samples.append(rates.copy())
        if t_n >= t_next - 1e-12:
            t_next += step_s
        t_c = t_n
        x_c = x_n.copy()
    n_samples = len(times)
    times_a = np.empty(n_samples)
    samples_a = np.empty((n_samples, n, 3))
    for j in range(n_samples):
        times_a[j] = times[j]
        sample = samples[j]
        for i in range(n):
            for c in range(3):
                samples_a[j, i, c] = sample[i, c]
    tau = np.empty(n_steps + 1)
    for j in range(n_steps + 1):
        tau[j] = t_s + j * ts_s
    out_rates = np.empty((n, n_steps + 1, 3))
    if n_samples == 1:
        for j in range(n_steps + 1):
            for i in range(n):
                for c in range(3):
                    out_rates[i, j, c] = samples_a[0, i, c]
        return out_rates
    preview_interpolate_kernel(times_a, samples_a, tau, out_rates)
    return out_rates


def preview_rates(
    compiled: CompiledEvaluation,
    t_s: float,
    x: np.ndarray,
    rates0: np.ndarray,
    n_steps: int,
    ts_s: float,
    step_s: float,
) -> np.ndarray | None:
    """The roll-out of ``FormationGuidance.preview_rates`` after its first column, or None if not served.

    ``rates0`` (N, 3) is the command at ``(t_s, x)`` and the guidance's state is the one the roll-out
    starts from (the method's, after its first evaluation); it is left as it is.
    """
    self = compiled
    g = self.guidance
    mgr = g.waypoints
    hold = g.altitude_hold
    if mgr._prev_pos is None or g.airspeed_m_s is None or not self._manager_ok(mgr):
        return None
    integral = hold.integral_m_s
    if not (type(integral) is np.ndarray and integral.dtype == np.float64 and integral.shape == (self.n,)):
        return None
    if x.dtype != np.float64 or not x.flags.c_contiguous:
        x = np.ascontiguousarray(x, dtype=np.float64)
    return _preview_kernel(
        float(t_s), x, np.ascontiguousarray(rates0, dtype=np.float64), int(n_steps), float(ts_s),
        float(step_s),
        mgr.index, mgr.reached_time_s, mgr.miss_distance_m, mgr.closest_time_s, mgr._leg_start, mgr._last_dir,
        mgr._prev_pos, float(mgr._prev_t), integral, g._last_t is not None,
        0.0 if g._last_t is None else float(g._last_t), mgr.waypoints_ned_m, mgr.counts,
        float(mgr.acceptance_radius_m), jw.SWITCHING_CODES[mgr.switching], float(mgr.lookahead_m),
        self.lookahead_on, self.slots, self.has_slots, self.leader, self.follower, self.root, self.exempt,
        self.depth_order, self.frame, self.slot_lookahead_m, self.altitude_on, self.kp_alt, self.ki_alt,
        self.max_climb, jl._vector(g.airspeed_m_s, self.n), self.los_prm, self.centres, self.radius,
        self.fpar, self.ipar,
    )  # fmt: skip
