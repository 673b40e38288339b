"""Dynamic inversion: body-rate inner loop and attitude/sideslip outer loop (paper, Fig. 13).

Inner loop
    The onboard model gives ``omega_dot = F(x, throttle) + G(x) delta``
    (:class:`~uav_jsbsim.control.onboard.OnboardModel`). For a virtual input
    v (the wanted [p_dot, q_dot, r_dot]) the deflections
    ``delta = G^-1 (v - F)`` make each axis an integrator ``omega_dot = v``
    (exactly when onboard and truth models agree and no surface saturates).
    :class:`RateDI` closes it with a proportional rate loop
    ``v = K_omega (omega_ref - omega)``, so each axis becomes a first-order lag
    with time constant 1/K_omega; :class:`~uav_jsbsim.control.mpc.RateMPC`
    plans v with preview instead.

Outer loop
    :class:`AttitudeDI` chooses the wanted phi_dot, theta_dot, beta_dot by PI
    laws on the errors of phi, theta, beta and inverts the kinematics to get
    the body-rate command (see :meth:`AttitudeDI.rate_command`), which the
    inner loop (DI + P, or DI + MPC) tracks.

Input latency
    Both backends apply a command one step late (it acts on the motion from
    t_{k+1} on). With ``input_delay_s > 0`` the controllers predict the state
    that far ahead with the onboard model (one Euler step under the previous
    command) and invert at the predicted state, which removes the delay from
    the loop as far as the model is right. With ``input_delay_s = 0`` the
    discrete DI-P loop is ``omega_{k+2} = omega_{k+1} + dt K (r - omega_k)``:
    stable for K dt < 1 and well damped (real poles) for K dt < 1/4; the
    default K = 20 1/s at dt = 5 ms gives K dt = 0.1, poles 0.887 and 0.113.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uav_jsbsim import _jit
from uav_jsbsim._fastnp import clip
from uav_jsbsim.angles import wrap_pi
from uav_jsbsim.control import _jit_attitude, _jit_control
from uav_jsbsim.control.airspeed import KI_AIRSPEED_1_M, KP_AIRSPEED_S_M, AirspeedPI
from uav_jsbsim.control.base import Controller, Reference, StepInfo
from uav_jsbsim.control.onboard import MAX_MEMBERS_FLOATS, OnboardModel
from uav_jsbsim.model import _jit_twin
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import ALPHA, BETA, N_CMD, N_STATE, PHI, RATES, THETA, THR, VT, as_members
from uav_jsbsim.validate import member_count, non_negative, per_axis, positive

#: Default rate-loop gain K_omega of :class:`RateDI` per axis (1/s): a 0.05 s
#: first-order response of p, q and r.
K_RATE_1_S = (20.0, 20.0, 20.0)
#: Default proportional gains of the attitude DI on [phi, theta, beta] (1/s),
#: five times slower than the rate loop so the loops stay separated.
K_ATT_1_S = (4.0, 4.0, 4.0)
#: Default integral gains (1/s^2): k^2 / 4 gives a critically damped
#: s^2 + k s + ki of the inverted (integrator) attitude dynamics.
KI_ATT_1_S2 = (4.0, 4.0, 4.0)
#: Default bound on the body-rate command of the attitude DI (rad/s).
RATE_CMD_MAX_RAD_S = (1.5, 1.0, 1.0)
#: How a controller evaluates its tick: ``"auto"`` (``"jit"`` where it can run, else floats up
#: to :data:`~uav_jsbsim.control.onboard.MAX_MEMBERS_FLOATS` members and arrays beyond),
#: ``"floats"`` (member by member on Python floats), ``"arrays"`` (vectorised over members)
#: or ``"jit"`` (one compiled kernel per tick, :mod:`uav_jsbsim.control._jit_control`: needs
#: numba, the stock :class:`~uav_jsbsim.model.twin.Environment` and, for the MPC, a size
#: where the kernel reproduces numpy's BLAS product). All give the same bits; only the speed
#: differs.
PATHS = ("auto", "floats", "arrays", "jit")


def _f64(a: np.ndarray) -> np.ndarray:
    """``a`` as a writeable C-contiguous float64 array (copied only if it is not): one kernel signature."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def dynamic_inversion(
    model: OnboardModel, x: np.ndarray, v: np.ndarray, throttle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Deflections (N, 3) that give the angular accelerations ``v`` (N, 3) (rad/s^2).

    ``delta = G(x)^-1 (v - F(x, throttle))`` clipped to the aircraft's limits;
    also returns which deflections saturated (N, 3) bool. See
    :meth:`OnboardModel.invert`.
    """
    return model.invert(x, v, throttle)


def rate_reference(ref: Reference, n_members: int, *, preview: bool = False) -> np.ndarray:
    """Validated ``ref.rates_rad_s`` as (N, H + 1, 3); a (N, 3) array counts as H = 0."""
    if ref.rates_rad_s is None:
        raise ValueError("this controller tracks body rates: Reference.rates_rad_s must be given")
    rates = np.asarray(ref.rates_rad_s, dtype=float)
    if rates.ndim == 2:
        rates = rates[:, None, :]
    if rates.ndim != 3 or rates.shape[0] != n_members or rates.shape[2] != 3:
        raise ValueError(
            f"Reference.rates_rad_s must have shape (N, H + 1, 3) with N = {n_members}, got {rates.shape}"
        )
    return rates if preview else rates[:, :1, :]


class SurfaceLoop(Controller):
    """Plumbing shared by the DI controllers: onboard model, airspeed loop, latency.

    Parameters
    ----------
    params, env : the onboard model (may differ from the truth model)
    n_members : number of members
    dt_s : control period (s)
    input_delay_s : prediction time for the latency compensation (s), 0 disables
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains
    path : ``"auto"``, ``"floats"``, ``"arrays"`` or ``"jit"`` (see :data:`PATHS`)
    jit_fits : whether the subclass's own arithmetic fits the compiled tick (e.g. the MPC's size)
    """

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None,
        n_members: int,
        dt_s: float,
        input_delay_s: float,
        kp_airspeed_s_m: float,
        ki_airspeed_1_m: float,
        path: str = "auto",
        jit_fits: bool = True,
    ) -> None:
        self.n_members = member_count(n_members)
        self.dt_s = positive("dt_s", dt_s)
        self.input_delay_s = non_negative("input_delay_s", input_delay_s)
        self.params = params
        self.env = env if env is not None else Environment()
        self.model = OnboardModel(params, self.env)
        lo, hi = params.limits["throttle"]
        self.airspeed = AirspeedPI(
            dt_s=self.dt_s, n_members=self.n_members, kp_s_m=kp_airspeed_s_m, ki_1_m=ki_airspeed_1_m,
            throttle_min=lo, throttle_max=hi,
        )  # fmt: skip
        if path not in PATHS:
            raise ValueError(f"path must be one of {PATHS}, got {path!r}")
        if path == "floats" and not self.model.supports_floats():
            raise ValueError(
                "path 'floats' needs scalar parameters (these have per-member arrays); use 'arrays'"
            )
        jit_consts = _jit_twin.constants_rows(params, self.n_members) if _jit.ENABLED else None
        jit_ok = jit_fits and jit_consts is not None and _jit_twin.supports(self.env)
        if path == "jit" and not jit_ok:
            raise ValueError(
                "path 'jit' needs numba (and UAV_JSBSIM_JIT not 'off'), the stock Environment, "
                "parameters that are scalars or (N,) arrays and, for the MPC, a horizon <= 256 with "
                "n_members * horizon^2 <= 262144 (or one member); use 'auto'"
            )
        if path == "auto":
            if jit_ok:
                path = "jit"
            elif self.n_members <= MAX_MEMBERS_FLOATS and self.model.supports_floats():
                path = "floats"
            else:
                path = "arrays"
        #: the path the tick runs: "floats", "arrays" or "jit" ("auto" resolved)
        self.path = path
        #: True: the tick runs on Python floats member by member
        self.floats = path == "floats"
        if path == "jit":
            # The compiled tick's inputs that never change (see uav_jsbsim.control._jit_control).
            self._jit_consts = jit_consts
            self._jit_env = _jit_twin.environment_row(self.env)
            self._jit_layers = _jit_twin.layer_table(self.env.atmosphere)
        self._u_trim = np.zeros((self.n_members, N_CMD))
        self._u_prev = np.zeros((self.n_members, N_CMD))
        self._u_prev_l = self._u_prev.tolist()

    @property
    def last_command(self) -> np.ndarray:
        """The command (N, 4) returned by the last step (the trim after reset)."""
        return self._u_prev

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        u = np.broadcast_to(as_members(u_trim, N_CMD), (self.n_members, N_CMD))
        self._u_trim = u.copy()
        self._u_prev = u.copy()
        self._u_prev_l = self._u_prev.tolist()
        self.airspeed.reset(u[:, THR])

    def _members(self, x: np.ndarray) -> np.ndarray:
        x = as_members(x, N_STATE)
        if x.shape[0] != self.n_members:
            raise ValueError(f"state has {x.shape[0]} members, controller has {self.n_members}")
        return x

    def _predicted(self, x: np.ndarray) -> np.ndarray:
        return self.model.predict(x, self._u_prev, self.input_delay_s)

    def _command(self, delta: np.ndarray, throttle: np.ndarray) -> np.ndarray:
        u = np.empty((self.n_members, N_CMD))
        u[:, :3] = delta
        u[:, THR] = throttle
        self._u_prev = u
        self._u_prev_l = u.tolist()
        return u.copy()

    # --- the float path (a few members) -----------------------------------------------

    def _front_floats(self, x: np.ndarray, ref: Reference) -> tuple[list, list, list]:
        """State rows, throttle and latency-predicted rows on floats: ``(xl, throttle, xpl)``."""
        xl = x.tolist()
        vt_ref = np.broadcast_to(np.asarray(ref.airspeed_m_s, dtype=float), (self.n_members,)).tolist()
        throttle = self.airspeed.step_floats([xi[VT] for xi in xl], vt_ref)
        xpl = self.model.predict_floats(xl, self._u_prev_l, self.input_delay_s)
        return xl, throttle, xpl

    def _command_floats(self, delta: list, throttle: list) -> np.ndarray:
        ul = [[d[0], d[1], d[2], t] for d, t in zip(delta, throttle, strict=True)]
        self._u_prev_l = ul
        self._u_prev = np.array(ul)
        return np.array(ul)

    # --- the compiled path ------------------------------------------------------------------

    def _airspeed_ref(self, ref: Reference) -> np.ndarray:
        """``ref.airspeed_m_s`` as a fresh (N,) float64 array."""
        vt_ref = np.empty(self.n_members)
        vt_ref[:] = ref.airspeed_m_s
        return vt_ref

    def _jit_config(self, *values: float) -> np.ndarray:
        """The configuration row of the compiled tick: airspeed loop, latency, then ``values``."""
        return np.array([*self.airspeed.kernel_config(), self.input_delay_s, *values], dtype=float)

    def _command_jit(self, u: np.ndarray, xp: np.ndarray, v: np.ndarray, throttle: np.ndarray, done: bool):
        """Finish a compiled tick: the command ``u`` (N, 4) and the saturation, from numpy if not ``done``.

        A solve the kernel left to numpy (non-finite, singular or subnormal pivot) is
        numpy's :meth:`OnboardModel.invert` at the predicted state (it raises for a
        singular matrix, as the other paths do). Returns ``(u copy, saturated or None)``.
        """
        saturated = None
        if not done:
            delta, saturated = self.model.invert(xp, v, throttle)
            u[:, :3] = delta
            u[:, THR] = throttle
        self._u_prev = u
        self._u_prev_l = None  # the float path's copy is not kept on this path
        return u.copy(), saturated


class RateDI(SurfaceLoop):
    """Dynamic inversion with a proportional body-rate loop.

    ``v = K_omega (omega_ref - omega)``, ``delta = G^-1 (v - F)``.

    Parameters
    ----------
    params, env : onboard model
    n_members : number of members
    dt_s : control period (s)
    k_rate_1_s : K_omega per axis (1/s), default :data:`K_RATE_1_S`
    input_delay_s : latency compensation (s), see the module docstring
    kp_airspeed_s_m, ki_airspeed_1_m : airspeed loop gains
    path : ``"auto"``, ``"floats"``, ``"arrays"`` or ``"jit"`` (see :data:`PATHS`; the same results)

    Reference fields used: ``rates_rad_s`` (column 0), ``airspeed_m_s``.
    """

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float = 0.005,
        k_rate_1_s: float | Sequence[float] = K_RATE_1_S,
        input_delay_s: float = 0.0,
        kp_airspeed_s_m: float = KP_AIRSPEED_S_M,
        ki_airspeed_1_m: float = KI_AIRSPEED_1_M,
        path: str = "auto",
    ) -> None:
        super().__init__(
            params=params, env=env, n_members=n_members, dt_s=dt_s, input_delay_s=input_delay_s,
            kp_airspeed_s_m=kp_airspeed_s_m, ki_airspeed_1_m=ki_airspeed_1_m, path=path,
        )  # fmt: skip
        self.k_rate_1_s = per_axis("k_rate_1_s", k_rate_1_s, allow_zero=False)
        self._k_rate_l = self.k_rate_1_s.tolist()
        if self.path == "jit":
            self._jit_cfg = self._jit_config(*self._k_rate_l)

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self._members(x)
        if self.floats:
            return self._step_floats(x, ref)
        if self.path == "jit":
            return self._step_jit(x, ref)
        omega_ref = rate_reference(ref, self.n_members)[:, 0, :]
        throttle = self.airspeed.step(x[:, VT], ref.airspeed_m_s)
        xp = self._predicted(x)
        v = self.k_rate_1_s * (omega_ref - xp[:, RATES])
        delta, saturated = self.model.invert(xp, v, throttle)
        info = StepInfo.empty(self.n_members)
        info.rate_cmd_rad_s = omega_ref.copy()
        info.extra = {"v_rad_s2": v, "di_saturated": saturated}
        return self._command(delta, throttle), info

    def _step_floats(self, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        omega_ref = rate_reference(ref, self.n_members)[:, 0, :]
        _, throttle, xpl = self._front_floats(x, ref)
        k = self._k_rate_l
        v = [
            [k[0] * (w[0] - xp[9]), k[1] * (w[1] - xp[10]), k[2] * (w[2] - xp[11])]
            for w, xp in zip(omega_ref.tolist(), xpl, strict=True)
        ]  # K_omega (omega_ref - omega) at the predicted rates (state columns 9..11)
        delta, saturated = self.model.invert_floats(xpl, v, throttle)
        info = StepInfo.empty(self.n_members)
        info.rate_cmd_rad_s = omega_ref.copy()
        info.extra = {"v_rad_s2": np.array(v), "di_saturated": saturated}
        return self._command_floats(delta, throttle), info

    def _step_jit(self, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        n = self.n_members
        omega_ref = rate_reference(ref, n)[:, 0, :]
        code, (throttle, integral_new, xp, v, saturated, u) = self._tick_kernel(
            x, ref, omega_ref, self._u_prev
        )
        self.airspeed.kernel_commit(integral_new)
        u, numpy_sat = self._command_jit(u, xp, v, throttle, code == _jit_control.DONE)
        info = StepInfo.empty(n)
        info.rate_cmd_rad_s = omega_ref.copy()
        info.extra = {"v_rad_s2": v, "di_saturated": saturated if numpy_sat is None else numpy_sat}
        return u, info

    def _tick_kernel(self, x: np.ndarray, ref: Reference, omega_ref: np.ndarray, u_prev: np.ndarray) -> tuple:
        """The compiled tick on fresh outputs: ``(code, outputs)``; nothing of the controller is written."""
        n = self.n_members
        trim, integral = self.airspeed.kernel_state()
        throttle, integral_new = np.empty(n), np.empty(n)
        xp, v, u = np.empty((n, N_STATE)), np.empty((n, 3)), np.empty((n, N_CMD))
        saturated = np.empty((n, 3), dtype=bool)
        code = _jit_control.rate_di_tick(
            _f64(x), _f64(omega_ref), self._airspeed_ref(ref), u_prev, trim, integral, self._jit_consts,
            self._jit_env, self._jit_layers, self._jit_cfg, throttle, integral_new, xp, v, saturated, u,
        )  # fmt: skip
        return code, (throttle, integral_new, xp, v, saturated, u)

    def warm_up(self, x: np.ndarray, ref: Reference) -> None:
        """Compile (or load) the compiled tick before the run, on copies: the controller is untouched."""
        if self.path == "jit":
            x = self._members(x)
            self._tick_kernel(x, ref, rate_reference(ref, self.n_members)[:, 0, :], self._u_prev.copy())


class AttitudeDI(Controller):
    """Outer PI dynamic inversion of phi, theta, beta on top of a rate inner loop.

    Wanted rates of the controlled variables (PI on the errors e = ref - y)::

        [phi_dot, theta_dot, beta_dot]_d = K e + K_i integral(e)

    and the body rates that produce them, from the Euler kinematics and the
    twin's wind-frame sideslip equation::

        phi_dot   = p + tan(theta) (q sin(phi) + r cos(phi))
        theta_dot = q cos(phi) - r sin(phi)
        beta_dot  = p sin(alpha) - r cos(alpha) + h(x, u)
        h = (Y + m g2 - FT cos(alpha) sin(beta)) / (m VT)

    i.e. ``M(x) [p, q, r] = [phi_dot_d, theta_dot_d, beta_dot_d - h]`` with
    ``M = [[1, tan(theta) sin(phi), tan(theta) cos(phi)], [0, cos(phi), -sin(phi)],
    [sin(alpha), 0, -cos(alpha)]]``, ``det M = -(cos(phi) cos(alpha) + tan(theta) sin(alpha))``.
    h is taken from the onboard model at the current state and last command
    (it depends weakly on the deflections through CY_da, CY_dr; the integrator
    absorbs the difference). M is singular only near cos(phi) cos(alpha)
    cos(theta) + sin(theta) sin(alpha) = 0 (bank near 90 deg) and at theta =
    +-90 deg (Euler singularity); there the rate command is held at its last
    value. The command is clipped to ``rate_cmd_max_rad_s``; the integrators
    of a clipped member stop (anti-windup).

    When the inner loop runs compiled (``path="jit"``), so does this outer loop
    (:mod:`uav_jsbsim.control._jit_attitude`, in one call with a RateDI tick; the same
    bits); a tick whose 3x3 solve the kernel cannot reproduce (a non-finite entry, a zero
    or subnormal pivot) runs this numpy code instead.

    Parameters
    ----------
    params, env : onboard model
    n_members : number of members
    dt_s : control period (s)
    k_att_1_s : proportional gains on [phi, theta, beta] errors (1/s)
    ki_att_1_s2 : integral gains (1/s^2)
    rate_cmd_max_rad_s : bound on |p_c|, |q_c|, |r_c| (rad/s)
    inner : ``"di"`` (:class:`RateDI`) or ``"mpc"`` (:class:`~uav_jsbsim.control.mpc.RateMPC`)
    inner_options : keyword arguments of the inner controller (its gains,
        ``input_delay_s``, airspeed gains, MPC weights and solver)

    Reference fields used: ``attitude_rad`` (N, 3) [phi, theta, beta], ``airspeed_m_s``.
    """

    def __init__(
        self,
        *,
        params: AircraftParams,
        env: Environment | None = None,
        n_members: int = 1,
        dt_s: float = 0.005,
        k_att_1_s: float | Sequence[float] = K_ATT_1_S,
        ki_att_1_s2: float | Sequence[float] = KI_ATT_1_S2,
        rate_cmd_max_rad_s: float | Sequence[float] = RATE_CMD_MAX_RAD_S,
        inner: str = "di",
        inner_options: Mapping[str, Any] | None = None,
    ) -> None:
        self.k_att_1_s = per_axis("k_att_1_s", k_att_1_s)
        self.ki_att_1_s2 = per_axis("ki_att_1_s2", ki_att_1_s2)
        self.rate_cmd_max_rad_s = per_axis("rate_cmd_max_rad_s", rate_cmd_max_rad_s, allow_zero=False)
        options = dict(inner_options or {})
        common = {"params": params, "env": env, "n_members": n_members, "dt_s": dt_s}
        if inner == "di":
            self.inner: SurfaceLoop = RateDI(**common, **options)
        elif inner == "mpc":
            from uav_jsbsim.control.mpc import RateMPC

            options.setdefault("ts_s", dt_s)
            self.inner = RateMPC(**common, **options)
        else:
            raise ValueError(f"inner loop must be 'di' or 'mpc', got {inner!r}")
        self.dt_s = self.inner.dt_s
        self.n_members = self.inner.n_members
        self.model = self.inner.model
        self._integral = np.zeros((self.n_members, 3))
        self._rate_cmd = np.zeros((self.n_members, 3))
        #: True: the outer loop runs compiled (:mod:`uav_jsbsim.control._jit_attitude`), in one call
        #: with the inner tick when that is a RateDI; needs the inner loop's compiled path
        self.jit = self.inner.path == "jit"
        if self.jit:
            self._jit_cfg = np.array(
                [*self.k_att_1_s.tolist(), *self.ki_att_1_s2.tolist(), *self.rate_cmd_max_rad_s.tolist(),
                 self.dt_s], dtype=float,
            )  # fmt: skip
            self._inner_di = isinstance(self.inner, RateDI)

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        self.inner.reset(x0, u_trim)
        self._integral = np.zeros((self.n_members, 3))
        x0 = np.broadcast_to(as_members(x0, N_STATE), (self.n_members, N_STATE))
        self._rate_cmd = x0[:, RATES].copy()

    def rate_command(self, x: np.ndarray, wanted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body rates (N, 3) that give ``wanted`` = [phi_dot, theta_dot, beta_dot] (N, 3).

        Returns the rates and a (N,) bool mask of members where the inversion
        was singular (those keep their last command).
        """
        phi, theta, alpha = x[:, PHI], x[:, THETA], x[:, ALPHA]
        sf, cf, tt = np.sin(phi), np.cos(phi), np.tan(theta)
        sa, ca = np.sin(alpha), np.cos(alpha)
        h = self.model.beta_dot_force_term(x, self.inner.last_command)
        m = np.zeros((x.shape[0], 3, 3))
        m[:, 0, 0] = 1.0
        m[:, 0, 1] = tt * sf
        m[:, 0, 2] = tt * cf
        m[:, 1, 1] = cf
        m[:, 1, 2] = -sf
        m[:, 2, 0] = sa
        m[:, 2, 2] = -ca
        det = -(cf * ca + tt * sa)
        singular = (np.abs(det) < 1e-3) | (np.abs(np.cos(theta)) < 1e-3)
        rhs = wanted.copy()
        rhs[:, 2] -= h
        m[singular] = np.eye(3)  # placeholder rows so the batched solve never fails
        rates = np.linalg.solve(m, rhs[:, :, None])[:, :, 0]
        rates[singular] = self._rate_cmd[singular]
        return rates, singular

    def warm_up(self, x: np.ndarray, ref: Reference) -> None:
        """Compile (or load) the ticks, on copies (a rate reference of the present rates): nothing written."""
        x = self.inner._members(x)
        rates = np.ascontiguousarray(x[:, RATES])[:, None, :]
        self.inner.warm_up(x, Reference(airspeed_m_s=ref.airspeed_m_s, rates_rad_s=rates))
        if self.jit:
            att = ref.attitude_rad if ref.attitude_rad is not None else x[:, [PHI, THETA, BETA]]
            self._outer_kernel(x, np.broadcast_to(np.asarray(att, dtype=float), (self.n_members, 3)), ref)

    def step(self, t_s: float, x: np.ndarray, ref: Reference) -> tuple[np.ndarray, StepInfo]:
        x = self.inner._members(x)
        if ref.attitude_rad is None:
            raise ValueError("AttitudeDI needs Reference.attitude_rad (N, 3) = [phi, theta, beta] (rad)")
        att_ref = np.broadcast_to(np.asarray(ref.attitude_rad, dtype=float), (self.n_members, 3))
        if self.jit:
            out = self._step_jit(t_s, x, att_ref, ref)
            if out is not None:
                return out
        return self._step_numpy(t_s, x, att_ref, ref)

    def _step_numpy(
        self, t_s: float, x: np.ndarray, att_ref: np.ndarray, ref: Reference
    ) -> tuple[np.ndarray, StepInfo]:
        """The reference tick (numpy): PI on the attitude errors, :meth:`rate_command`, clip, inner loop."""
        err = att_ref - x[:, [PHI, THETA, BETA]]
        err[:, 0] = wrap_pi(err[:, 0])  # bank error the short way round
        integral = self._integral + err * self.dt_s
        wanted = self.k_att_1_s * err + self.ki_att_1_s2 * integral
        rates, _ = self.rate_command(x, wanted)
        clipped = clip(rates, -self.rate_cmd_max_rad_s, self.rate_cmd_max_rad_s)
        frozen = (clipped != rates).any(axis=1)
        self._integral = np.where(frozen[:, None], self._integral, integral)
        self._rate_cmd = clipped
        inner_ref = Reference(airspeed_m_s=ref.airspeed_m_s, rates_rad_s=clipped[:, None, :])
        u, info = self.inner.step(t_s, x, inner_ref)
        info.rate_cmd_rad_s = clipped.copy()
        info.extra["attitude_rate_wanted"] = wanted
        return u, info

    # --- the compiled path ------------------------------------------------------------------

    def _outer_kernel(self, x: np.ndarray, att_ref: np.ndarray, ref: Reference) -> tuple:
        """The compiled outer loop (and RateDI tick) on fresh outputs: ``(code, outputs)``; nothing written.

        ``outputs`` = ``(wanted, clipped, integral_new)`` and, with a RateDI inner loop, its
        ``(throttle, airspeed integral, xp, v, saturated, u)``.
        """
        n, inner = self.n_members, self.inner
        x, att_ref = _f64(x), _f64(att_ref)
        integral, rate_cmd = _f64(self._integral), _f64(self._rate_cmd)
        wanted, clipped, integral_new = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        if not self._inner_di:
            done = _jit_attitude.attitude_outer(
                x, att_ref, integral, rate_cmd, inner._u_prev, inner._jit_consts, inner._jit_env,
                inner._jit_layers, self._jit_cfg, wanted, clipped, integral_new,
            )  # fmt: skip
            return (_jit_control.DONE if done else _jit_attitude.OUTER_NUMPY), (wanted, clipped, integral_new)
        trim, air_integral = inner.airspeed.kernel_state()
        vt_ref = np.empty(n)
        vt_ref[:] = ref.airspeed_m_s
        throttle, air_integral_new = np.empty(n), np.empty(n)
        xp, v, u = np.empty((n, N_STATE)), np.empty((n, 3)), np.empty((n, N_CMD))
        saturated = np.empty((n, 3), dtype=bool)
        code = _jit_attitude.attitude_di_tick(
            x, att_ref, integral, rate_cmd, vt_ref, inner._u_prev, trim, air_integral,
            inner._jit_consts, inner._jit_env, inner._jit_layers, self._jit_cfg, inner._jit_cfg,
            wanted, clipped, integral_new, throttle, air_integral_new, xp, v, saturated, u,
        )  # fmt: skip
        return code, (wanted, clipped, integral_new, throttle, air_integral_new, xp, v, saturated, u)

    def _step_jit(
        self, t_s: float, x: np.ndarray, att_ref: np.ndarray, ref: Reference
    ) -> tuple[np.ndarray, StepInfo] | None:
        """:meth:`_step_numpy` compiled (the same bits); None: the outer solve is left to numpy."""
        code, out = self._outer_kernel(x, att_ref, ref)
        if code == _jit_attitude.OUTER_NUMPY:
            return None
        wanted, clipped, integral_new = out[:3]
        self._integral = integral_new
        self._rate_cmd = clipped
        inner = self.inner
        if not self._inner_di:
            u, info = inner.step(
                t_s, x, Reference(airspeed_m_s=ref.airspeed_m_s, rates_rad_s=clipped[:, None, :])
            )
        else:  # RateDI._step_jit after its kernel
            throttle, air_integral_new, xp, v, saturated, u = out[3:]
            inner.airspeed.kernel_commit(air_integral_new)
            u, numpy_sat = inner._command_jit(u, xp, v, throttle, code == _jit_control.DONE)
            info = StepInfo.empty(self.n_members)
            info.extra = {"v_rad_s2": v, "di_saturated": saturated if numpy_sat is None else numpy_sat}
        info.rate_cmd_rad_s = clipped.copy()
        info.extra["attitude_rate_wanted"] = wanted
        return u, info
