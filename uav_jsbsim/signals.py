"""Reference signals (square, sawtooth, sine, step, constant) evaluated on time arrays.

Vectorised over time so that the MPC's preview (the reference at t, t + Ts,
..., t + H Ts) is one call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np


@dataclass(frozen=True)
class Signal:
    """A scalar reference signal r(t).

    Before ``start_s`` the value is ``offset``. After it:

    - ``constant``: offset + amplitude
    - ``step``: offset + amplitude
    - ``square``: offset + amplitude for the first ``duty`` of each period, offset - amplitude after
    - ``sawtooth``: ramps from offset - amplitude to offset + amplitude over each period, then drops
    - ``sine``: offset + amplitude sin(2 pi (t - start_s) / period_s)

    Units are those of the quantity it drives (rad, rad/s, m/s).
    """

    shape: Literal["constant", "step", "square", "sawtooth", "sine"] = "constant"
    amplitude: float = 0.0
    offset: float = 0.0
    period_s: float = 1.0
    start_s: float = 0.0
    duty: float = 0.5

    def __post_init__(self) -> None:
        if not self.period_s > 0:
            raise ValueError(f"period_s must be > 0, got {self.period_s}")
        if not 0 < self.duty < 1:
            raise ValueError(f"duty must be between 0 and 1, got {self.duty}")

    def __call__(self, t_s: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        tau = t - self.start_s
        on = tau >= 0
        if self.shape in ("constant", "step"):
            v = np.full_like(t, self.amplitude)
        elif self.shape == "square":
            frac = np.mod(tau, self.period_s) / self.period_s
            v = np.where(frac < self.duty, self.amplitude, -self.amplitude)
        elif self.shape == "sawtooth":
            frac = np.mod(tau, self.period_s) / self.period_s
            v = self.amplitude * (2.0 * frac - 1.0)
        else:
            v = self.amplitude * np.sin(2.0 * math.pi * tau / self.period_s)
        return self.offset + np.where(on, v, 0.0)

    def edges_s(self, t_end_s: float) -> np.ndarray:
        """Times of the discontinuities up to ``t_end_s`` (square: both edges; sawtooth: drops)."""
        if self.shape == "square":
            k = np.arange(0, int(t_end_s / self.period_s) + 2)
            e = np.sort(np.concatenate([k * self.period_s, k * self.period_s + self.duty * self.period_s]))
        elif self.shape == "sawtooth":
            e = np.arange(1, int(t_end_s / self.period_s) + 2) * self.period_s
        elif self.shape == "step":
            e = np.array([0.0])
        else:
            e = np.array([])
        e = e + self.start_s
        return e[(e > 0) & (e < t_end_s)]
