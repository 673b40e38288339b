"""Transitional alias of :mod:`uav_jsbsim.kernels` (removed once no module imports it)."""

from uav_jsbsim.kernels import COMPILED as ENABLED
from uav_jsbsim.kernels import JIT_ENV, MODE, JitSettingError, kernel

__all__ = ["ENABLED", "JIT_ENV", "MODE", "RTOL", "JitSettingError", "kernel"]

RTOL = 1e-12
