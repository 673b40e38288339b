"""Airspeed hold on throttle, shared by every controller."""

from __future__ import annotations

import numpy as np

from uav_jsbsim.control._jit_control import AirspeedLoop, airspeed_rows
from uav_jsbsim.validate import non_negative, positive

#: Default proportional gain of the airspeed loop (throttle per m/s). At 25 m/s
#: and 1000 m one unit of throttle gives about 7.3 m/s^2 of VT_dot on the
#: Aerosonde, so this is a 0.7 1/s speed loop.
KP_AIRSPEED_S_M = 0.1
#: Default integral gain (throttle per m of accumulated airspeed error); with the
#: gain above the speed loop has two real poles near 0.25 and 0.6 1/s.
KI_AIRSPEED_1_M = 0.03


class AirspeedPI:
    """PI airspeed hold on throttle around the trim throttle, with anti-windup.

    ``throttle = throttle_trim + kp (VT_ref - VT) + ki * integral(VT_ref - VT)``,
    clipped to [throttle_min, throttle_max]. The integrator stops while the
    output is saturated in the direction of the error (conditional integration).
    The law is :func:`uav_jsbsim.control._jit_control.airspeed_pi`; the controllers'
    compiled ticks run it themselves and hand the new integral back (:meth:`commit`).

    Parameters
    ----------
    dt_s : control period (s)
    n_members : number of members (rows)
    kp_s_m : proportional gain (throttle per m/s)
    ki_1_m : integral gain (throttle per m)
    throttle_min, throttle_max : output limits (the aircraft's, 0..1 by default)
    """

    def __init__(
        self,
        *,
        dt_s: float,
        n_members: int = 1,
        kp_s_m: float = KP_AIRSPEED_S_M,
        ki_1_m: float = KI_AIRSPEED_1_M,
        throttle_min: float = 0.0,
        throttle_max: float = 1.0,
    ) -> None:
        self.dt_s = positive("dt_s", dt_s)
        self.kp_s_m = non_negative("kp_airspeed_s_m", kp_s_m)
        self.ki_1_m = non_negative("ki_airspeed_1_m", ki_1_m)
        if not throttle_min < throttle_max:
            raise ValueError(f"throttle limits must satisfy min < max, got {throttle_min}, {throttle_max}")
        self.throttle_min, self.throttle_max = float(throttle_min), float(throttle_max)
        self.n_members = int(n_members)
        self.reset(np.zeros(self.n_members))

    def reset(self, throttle_trim: np.ndarray) -> None:
        """Clear the integrator; ``throttle_trim`` (N,) is the feed-forward."""
        trim = np.broadcast_to(np.asarray(throttle_trim, dtype=float), (self.n_members,)).copy()
        #: the loop's settings as the kernels read them (the trim included)
        self.loop = AirspeedLoop(
            float(self.dt_s),
            float(self.kp_s_m),
            float(self.ki_1_m),
            self.throttle_min,
            self.throttle_max,
            trim,
        )
        #: :attr:`loop` as a plain tuple, as the controllers pass it (numba types it faster)
        self.loop_args = tuple(self.loop)
        #: (N,) integral of the airspeed error (m)
        self.integral_m = np.zeros(self.n_members)

    def commit(self, integral_m: np.ndarray) -> None:
        """Take the integral (N,) a controller's tick computed with :attr:`loop`."""
        self.integral_m = integral_m

    def step(self, vt_m_s: np.ndarray, vt_ref_m_s: np.ndarray) -> np.ndarray:
        """Throttle command (N,) for airspeeds ``vt_m_s`` (N,) (m/s) and references (N,) (m/s)."""
        vt = np.ascontiguousarray(vt_m_s, dtype=float)
        vt_ref = np.empty(self.n_members)
        vt_ref[:] = vt_ref_m_s
        throttle, self.integral_m = airspeed_rows(self.loop_args, vt, vt_ref, self.integral_m)
        return throttle
