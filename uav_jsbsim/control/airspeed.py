"""Airspeed hold on throttle, shared by every controller."""

from __future__ import annotations

import numpy as np

from uav_jsbsim._fastnp import clip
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
        self._trim = np.broadcast_to(np.asarray(throttle_trim, dtype=float), (self.n_members,)).copy()
        self._trim_l = self._trim.tolist()
        # The integrator as an array or as a list of floats, whichever step kind ran last
        # (the other is None until asked for).
        self._integral_a: np.ndarray | None = np.zeros(self.n_members)
        self._integral_l: list[float] | None = None

    @property
    def integral_m(self) -> np.ndarray:
        """(N,) integral of the airspeed error (m)."""
        if self._integral_a is None:
            self._integral_a = np.array(self._integral_l)
        return self._integral_a

    def kernel_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(trim, integral)`` as (N,) float64 arrays, for a compiled step (they are not written)."""
        return self._trim, self.integral_m

    def kernel_config(self) -> list[float]:
        """``[dt_s, kp_s_m, ki_1_m, throttle_min, throttle_max]``, for a compiled step."""
        return [self.dt_s, self.kp_s_m, self.ki_1_m, self.throttle_min, self.throttle_max]

    def kernel_commit(self, integral_m: np.ndarray) -> None:
        """Take the integral (N,) a compiled step computed (the same update as :meth:`step`)."""
        self._integral_a, self._integral_l = integral_m, None

    def step(self, vt_m_s: np.ndarray, vt_ref_m_s: np.ndarray) -> np.ndarray:
        """Throttle command (N,) for airspeeds ``vt_m_s`` (N,) and references (N,)."""
        err = np.broadcast_to(np.asarray(vt_ref_m_s, dtype=float), vt_m_s.shape) - vt_m_s
        previous = self.integral_m
        integral = previous + err * self.dt_s
        raw = self._trim + self.kp_s_m * err + self.ki_1_m * integral
        out = clip(raw, self.throttle_min, self.throttle_max)
        # Integrate only when it does not push further into the saturation.
        wind_up = ((raw > self.throttle_max) & (err > 0.0)) | ((raw < self.throttle_min) & (err < 0.0))
        self._integral_a, self._integral_l = np.where(wind_up, previous, integral), None
        return out

    def step_floats(self, vt_m_s: list[float], vt_ref_m_s: list[float]) -> list[float]:
        """:meth:`step` on lists of floats (the same bits; for a few members)."""
        previous = self._integral_l if self._integral_l is not None else self._integral_a.tolist()
        dt, kp, ki, lo, hi = self.dt_s, self.kp_s_m, self.ki_1_m, self.throttle_min, self.throttle_max
        out, kept = [], []
        for vt, ref, i0, trim in zip(vt_m_s, vt_ref_m_s, previous, self._trim_l, strict=True):
            err = ref - vt
            integral = i0 + err * dt
            raw = trim + kp * err + ki * integral
            out.append(lo if raw < lo else hi if raw > hi else raw)  # np.clip (NaN stays NaN)
            wind_up = (raw > hi and err > 0.0) or (raw < lo and err < 0.0)
            kept.append(i0 if wind_up else integral)
        self._integral_l, self._integral_a = kept, None
        return out
