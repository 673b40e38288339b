"""What the DI controllers share: the onboard model, the airspeed loop, the latency, the rate reference.

A leaf module: :mod:`uav_jsbsim.control.di`, :mod:`uav_jsbsim.control.mpc` and
:mod:`uav_jsbsim.control.pid` import from here, never from each other's internals.
"""

from __future__ import annotations

import numpy as np

from uav_jsbsim.control.airspeed import AirspeedPI
from uav_jsbsim.control.base import Controller, Reference
from uav_jsbsim.control.onboard import OnboardModel
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment
from uav_jsbsim.state import BETA, N_CMD, N_STATE, PHI, THETA, THR, as_members
from uav_jsbsim.validate import member_count, non_negative, positive

__all__ = ["SurfaceLoop", "as_f64", "attitude_reference", "checked_members", "rate_reference"]


def as_f64(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (copied only if it is not): one signature per kernel."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.array(a, dtype=np.float64, order="C")


def checked_members(x: np.ndarray, n_members: int) -> np.ndarray:
    """``x`` as (N, 12) rows, checked against the controller's member count."""
    x = as_members(x, N_STATE)
    if x.shape[0] != n_members:
        raise ValueError(f"state has {x.shape[0]} members, controller has {n_members}")
    return x


def attitude_reference(x: np.ndarray, ref: Reference, n_members: int, who: str, required: bool) -> np.ndarray:
    """``ref.attitude_rad`` as (N, 3) [phi, theta, beta] float64 (one row broadcast to every member);
    without one: refused naming ``who`` (``required``), else the present attitude (a warm-up)."""
    att = ref.attitude_rad
    if att is None:
        if required:
            raise ValueError(f"{who} needs Reference.attitude_rad (N, 3) = [phi, theta, beta] (rad)")
        att = x[:, [PHI, THETA, BETA]]
    att = np.asarray(att, dtype=float)
    if att.shape != (n_members, 3):  # one row for all members
        att = np.broadcast_to(att, (n_members, 3))
    return as_f64(att)


def rate_reference(ref: Reference, n_members: int, *, preview: bool = False) -> np.ndarray:
    """Validated ``ref.rates_rad_s`` as (N, H + 1, 3); a (N, 3) array counts as H = 0.

    Without ``preview`` only column 0 ("now") is kept: (N, 1, 3).
    """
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
    ) -> None:
        self.n_members = member_count(n_members)
        self.dt_s = positive("dt_s", dt_s)
        self.input_delay_s = non_negative("input_delay_s", input_delay_s)
        self.params = params
        self.env = env if env is not None else Environment()
        self.model = OnboardModel(params, self.env)
        #: the onboard model as the compiled tick reads it (with the latency's prediction time)
        self.onboard = self.model.record(self.n_members, self.input_delay_s)
        #: :attr:`onboard` as a plain tuple, as the ticks take it (numba types a plain tuple faster)
        self.onboard_args = tuple(self.onboard)
        lo, hi = params.limits["throttle"]
        self.airspeed = AirspeedPI(
            dt_s=self.dt_s,
            n_members=self.n_members,
            kp_s_m=kp_airspeed_s_m,
            ki_1_m=ki_airspeed_1_m,
            throttle_min=lo,
            throttle_max=hi,
        )
        self._u_prev = np.zeros((self.n_members, N_CMD))

    @property
    def last_command(self) -> np.ndarray:
        """The command (N, 4) returned by the last step (the trim after reset)."""
        return self._u_prev

    def reset(self, x0: np.ndarray, u_trim: np.ndarray) -> None:
        u = np.broadcast_to(as_members(u_trim, N_CMD), (self.n_members, N_CMD))
        self._u_prev = np.array(u, dtype=float)
        self.airspeed.reset(u[:, THR])

    def _members(self, x: np.ndarray) -> np.ndarray:
        """``x`` as (N, 12) C-contiguous float64, checked against the member count."""
        return as_f64(checked_members(x, self.n_members))

    def warm_up(self, x: np.ndarray, ref: Reference) -> None:
        """Compile (or load) the subclass's ``_tick`` before the run, on fresh outputs (the controller is
        untouched); a kind that plans over a preview (``preview_steps``) gets all of it, the others "now"."""
        x = self._members(x)
        rates = rate_reference(ref, self.n_members, preview=self.preview_steps > 0)
        self._tick(x, as_f64(rates if self.preview_steps else rates[:, 0, :]), ref)

    def _airspeed_ref(self, ref: Reference) -> np.ndarray:
        """``ref.airspeed_m_s`` as a fresh (N,) float64 array."""
        vt_ref = np.empty(self.n_members)
        vt_ref[:] = ref.airspeed_m_s
        return vt_ref
