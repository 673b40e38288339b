"""Optional compiled kernels (numba) for the per-tick laws: the same arithmetic, without the call overhead.

The guidance, formation laws and the DI + MPC tick are written twice: once with
numpy on (N, ...) arrays (the reference, and what runs when numba is missing),
and once as plain loops over members compiled by `numba <https://numba.pydata.org>`_
(``@kernel``), which on a formation of a few members removes the hundreds of
small numpy calls per tick that dominated the loop. The kernels perform the
same floating-point operations in the same order as the numpy code (no
``fastmath``, so no reassociation or fused multiply-adds) and call the same C
library for the transcendentals; where numpy uses its own SIMD versions of
``exp``, ``tan``, ``arctan2`` (some x86 CPUs with AVX-512) the two can differ in
the last bit, so the tests compare them to :data:`RTOL` and the stored-log
regression test keeps its tolerances.

Switch: the environment variable ``UAV_JSBSIM_JIT``

``auto`` (default)
    use the kernels when numba imports, else the numpy code;
``off``
    always the numpy code (for debugging, or to compare the two);
``on``
    require numba: importing the package fails with a clear message if it is missing.

The kernels are cached on disk next to their module (numba's ``cache=True``): the
first run on a machine compiles them (tens of seconds, once), later runs and
campaign workers load them.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

from .errors import UserError

__all__ = ["ENABLED", "JIT_ENV", "MODE", "RTOL", "JitSettingError", "kernel"]


class JitSettingError(UserError, ImportError):
    """``UAV_JSBSIM_JIT`` holds a value that cannot be honoured (raised when the package is imported)."""


#: the environment variable that selects the kernels
JIT_ENV = "UAV_JSBSIM_JIT"
_MODES = ("auto", "on", "off")
#: relative tolerance of the kernels against the numpy code (last-bit differences of exp/tan/atan2)
RTOL = 1e-12

MODE = os.environ.get(JIT_ENV, "auto").strip().lower() or "auto"
if MODE not in _MODES:
    raise JitSettingError(
        f"{JIT_ENV}={os.environ.get(JIT_ENV)!r} is not one of {', '.join(_MODES)}: "
        f"unset it (auto: compiled kernels when numba is installed) or set {JIT_ENV}=off"
    )

_numba = None
if MODE != "off":
    try:
        import numba as _numba
    except ImportError as exc:  # pragma: no cover - depends on the environment
        if MODE == "on":
            raise JitSettingError(
                f"{JIT_ENV}=on but numba cannot be imported ({exc}): pip install numba, "
                f"or unset {JIT_ENV} to run the (slower) numpy code"
            ) from exc

#: True when the compiled kernels are in use
ENABLED: bool = _numba is not None

F = TypeVar("F", bound=Callable)


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached, numpy's error model: 1/0 is inf, not an exception).

    Without numba (or with ``UAV_JSBSIM_JIT=off``) ``fn`` is returned unchanged:
    callers choose the numpy code then (:data:`ENABLED`), the plain function stays
    importable and testable.
    """
    if _numba is None:
        return fn
    return _numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
