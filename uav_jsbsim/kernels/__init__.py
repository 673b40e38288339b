"""The compile switch: every per-tick law is written once, as numba-compilable Python.

Each law (guidance, formation, DI/MPC, the twin, the air, the checks, the log)
is one body of plain Python on scalars and arrays, decorated with
:func:`kernel`. With numba (`numba.pydata.org <https://numba.pydata.org>`_)
the decorator compiles it (nopython, cached on disk); with
``UAV_JSBSIM_JIT=off`` it hands back the very same function, which then runs
uncompiled, slower, with the same results. No module chooses between two
implementations at run time: the switch lives here alone (the pattern of
poliastro's ``core/_jit.py``).

``UAV_JSBSIM_JIT``

``auto`` (default)
    compile when numba imports, else run the plain functions;
``on``
    require numba: importing the package fails with a clear message without it;
``off``
    run the plain functions (debugging, coverage, stepping through a law).

Numba evaluates with numpy's error model (``1/0`` is ``inf``, not an
exception) while plain Python raises on ``math.log(0)`` or a division of
Python floats by zero, so the laws guard those cases explicitly: both runs
behave the same.

The compiled code is cached on disk. Numba's cache watches only the file that
defines a function, not the files of the kernels it calls, so the cache folder
is keyed by a digest of every kernel source file of the package
(:func:`cache_key`): a change to any of them selects a fresh folder and
everything is compiled again, once.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from uav_jsbsim.errors import UserError

__all__ = ["CACHE_DIR", "COMPILED", "JIT_ENV", "MODE", "JitSettingError", "cache_key", "kernel"]


class JitSettingError(UserError, ImportError):
    """``UAV_JSBSIM_JIT`` holds a value that cannot be honoured (raised when the package is imported)."""


#: the environment variable that selects compiled or plain kernels
JIT_ENV = "UAV_JSBSIM_JIT"
_MODES = ("auto", "on", "off")
#: a marker every kernel source file contains (the decorator's name as written above a law)
_KERNEL_MARK = b"@kernel"
_PACKAGE_DIR = Path(__file__).resolve().parent.parent

MODE = os.environ.get(JIT_ENV, "auto").strip().lower() or "auto"
if MODE not in _MODES:
    raise JitSettingError(
        f"{JIT_ENV}={os.environ.get(JIT_ENV)!r} is not one of {', '.join(_MODES)}: "
        f"unset it (auto: compiled kernels when numba is installed) or set {JIT_ENV}=off"
    )


def cache_key(package_dir: Path = _PACKAGE_DIR) -> str:
    """Digest (16 hex digits) over the path and bytes of every kernel source file under ``package_dir``."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        data = path.read_bytes()
        if _KERNEL_MARK in data:
            digest.update(path.relative_to(package_dir).as_posix().encode())
            digest.update(b"\0")
            digest.update(data)
    return digest.hexdigest()[:16]


def _cache_dir() -> Path:
    """``$NUMBA_CACHE_DIR`` (or the user's cache folder) / ``uav_jsbsim-<cache_key()>``, created if needed."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME")
    root = Path(base) if base else Path.home() / ".cache"
    if not os.environ.get("NUMBA_CACHE_DIR"):
        root = root / "uav_jsbsim"
    folder = root / f"uav_jsbsim-{cache_key()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise PermissionError(folder)
    except OSError:  # a read-only home: a per-user temporary folder still caches within the session
        folder = Path(tempfile.gettempdir()) / f"uav_jsbsim-{os.getuid()}" / f"uav_jsbsim-{cache_key()}"
        folder.mkdir(parents=True, exist_ok=True)
    return folder


_numba = None
#: the folder numba caches the compiled kernels in (None when they run uncompiled)
CACHE_DIR: Path | None = None
if MODE != "off":
    try:
        import numba as _numba
        from numba.core import config as _numba_config
    except ImportError as exc:  # pragma: no cover - depends on the environment
        if MODE == "on":
            raise JitSettingError(
                f"{JIT_ENV}=on but numba cannot be imported ({exc}): pip install numba, "
                f"or unset {JIT_ENV} to run the laws uncompiled (slower, same results)"
            ) from exc
    else:
        CACHE_DIR = _cache_dir()
        # numba reads the folder when a cached function is first compiled or loaded, not at import
        _numba_config.CACHE_DIR = str(CACHE_DIR)

#: True when the laws run compiled
COMPILED: bool = _numba is not None

F = TypeVar("F", bound=Callable)


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, cached, numpy's error model), or hand it back unchanged.

    With ``UAV_JSBSIM_JIT=off`` (or without numba) ``fn`` itself is returned:
    the same body runs as plain Python.
    """
    if _numba is None:
        return fn
    return _numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
