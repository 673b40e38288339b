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
is keyed by a digest of every kernel source file of the package and of the
package modules they import (:func:`cache_key`): a change to any of them
selects a fresh folder and everything is compiled again, once.
"""

from __future__ import annotations

import ast
import hashlib
import os
import tempfile
import types
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from uav_jsbsim.errors import UserError

__all__ = [
    "CACHE_DIR",
    "COMPILED",
    "JIT_ENV",
    "LOCATION_MARK",
    "MODE",
    "JitSettingError",
    "cache_key",
    "kernel",
    "location_mark",
]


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


def _package_imports(path: Path, package_dir: Path) -> set[Path]:
    """The package's own modules that the module at ``path`` imports (absolute or relative imports)."""
    found: set[Path] = set()
    parts = path.relative_to(package_dir.parent).with_suffix("").parts
    for node in ast.walk(ast.parse(path.read_bytes())):
        if isinstance(node, ast.ImportFrom):
            base = parts[: len(parts) - node.level] if node.level else ()
            module = (*base, *(node.module.split(".") if node.module else ()))
            names = [(*module, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            module, names = (), [tuple(alias.name.split(".")) for alias in node.names]
        else:
            continue
        for dotted in (module, *names):
            if not dotted or dotted[0] != package_dir.name:
                continue
            target = package_dir.parent.joinpath(*dotted)
            for candidate in (target.with_suffix(".py"), target / "__init__.py"):
                if candidate.is_file():
                    found.add(candidate)
    return found


def cache_key(package_dir: Path = _PACKAGE_DIR) -> str:
    """Digest (16 hex digits) of every kernel source file and of the package modules they import.

    A compiled kernel freezes in the code of the kernels it calls and the
    constants it reads from other modules (state indices, gravity, record
    layouts), so the digest covers the import closure of the files that hold a
    ``@kernel``, not those files alone.
    """
    closure = {p for p in package_dir.rglob("*.py") if _KERNEL_MARK in p.read_bytes()}
    todo = list(closure)
    while todo:
        for dependency in _package_imports(todo.pop(), package_dir) - closure:
            closure.add(dependency)
            todo.append(dependency)
    digest = hashlib.sha256()
    for path in sorted(closure):
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _sources_stamp(package_dir: Path = _PACKAGE_DIR) -> str:
    """Digest of every package source file's path, size and modification time (no file is read)."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        stat = path.stat()
        digest.update(
            f"{path.relative_to(package_dir).as_posix()}\0{stat.st_size}\0{stat.st_mtime_ns}\0".encode()
        )
    return digest.hexdigest()[:16]


def _remembered_cache_key(root: Path, package_dir: Path = _PACKAGE_DIR) -> str:
    """:func:`cache_key`, remembered in ``root`` under the sources' stamp.

    Computing the key parses every kernel file, a few tenths of a second at every start of the package
    (each CLI command, campaign worker and test process); the stamp only reads the files' sizes and
    times, as numba's own cache index does. A file that cannot be read or written means computing it.
    """
    memo = root / "uav_jsbsim-keys" / _sources_stamp(package_dir)
    try:
        key = memo.read_text().strip()
    except OSError:
        key = ""
    if len(key) == 16:
        return key
    key = cache_key(package_dir)
    try:  # written aside then renamed: a process reading it meanwhile sees the whole key or none
        memo.parent.mkdir(parents=True, exist_ok=True)
        aside = memo.with_name(f"{memo.name}.{os.getpid()}")
        aside.write_text(key)
        os.replace(aside, memo)
    except OSError:
        pass
    return key


def location_mark(package_dir: Path = _PACKAGE_DIR) -> str:
    """A short digest of where the package's files are.

    numba files a function's machine code under its source file's folder, so two copies of the same
    sources (two virtual environments, two clones) share the cache folder (:func:`cache_key`) but not
    what is compiled in it: a file that says "compiled" must name the copy too (:data:`LOCATION_MARK`).
    """
    return hashlib.sha256(str(package_dir.resolve()).encode()).hexdigest()[:8]


#: :func:`location_mark` of this copy of the package
LOCATION_MARK = location_mark()


def _cache_dir() -> Path:
    """``$NUMBA_CACHE_DIR`` (or the user's cache folder) / ``uav_jsbsim-<cache_key()>``, created if needed."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME")
    root = Path(base) if base else Path.home() / ".cache"
    if not os.environ.get("NUMBA_CACHE_DIR"):
        root = root / "uav_jsbsim"
    key = _remembered_cache_key(root)
    folder = root / f"uav_jsbsim-{key}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise PermissionError(folder)
    except OSError:  # a read-only home: a per-user temporary folder still caches within the session
        folder = Path(tempfile.gettempdir()) / f"uav_jsbsim-{os.getuid()}" / f"uav_jsbsim-{key}"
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

#: the wrappers a kernel only other kernels call does without: the one that unboxes Python arguments
#: (the largest part of a small kernel's compile when it takes records) and the C-callback one
_NO_WRAPPERS = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}


def _renamed(fn: Callable, suffix: str) -> Callable:
    """A copy of ``fn`` (same code, globals, defaults, closure) whose qualified name ends in ``suffix``.

    numba names a function's cache files after its module and qualified name, and its cache index does
    not tell a compile with the Python wrapper from one without: the two dispatchers of a kernel need
    two names, or one would load the other's machine code.
    """
    copy = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__qualname__ = fn.__qualname__ + suffix
    copy.__module__, copy.__doc__ = fn.__module__, fn.__doc__
    copy.__kwdefaults__ = fn.__kwdefaults__
    copy.__annotations__ = dict(getattr(fn, "__annotations__", {}))
    return copy


if _numba is not None:
    from numba.core import types as _numba_types
    from numba.core.registry import CPUDispatcher as _CPUDispatcher

    class _Kernel(_CPUDispatcher):
        """A kernel's dispatcher: called from Python it compiles with the wrapper that unboxes Python
        arguments; called from another kernel it hands the call to its twin dispatcher
        ``_in_kernels``, the same function compiled without that wrapper (numba types a global by its
        ``_numba_type_``). A kernel tree is compiled once below its entry, without a Python wrapper at
        every node: the wrappers were about a fifth of the first run's compile time."""

        @property
        def _numba_type_(self):
            inner = self.__dict__.get("_in_kernels")
            return _numba_types.Dispatcher(inner if inner is not None else self)

        def get_call_template(self, args, kws):
            """Typing a call from another kernel: constants passed as arguments are typed as their plain
            types (``0`` as int64, not ``Literal[int](0)``), so that a kernel called with a constant at
            one place and a variable at another compiles once, not once per constant."""
            args = tuple(_numba_types.unliteral(a) for a in args)
            kws = {name: _numba_types.unliteral(a) for name, a in kws.items()}
            return super().get_call_template(args, kws)


F = TypeVar("F", bound=Callable)


def kernel(fn: F | None = None, *, inline: bool = False):
    """Compile ``fn`` with numba (nopython, cached, numpy's error model), or hand it back unchanged.

    With ``UAV_JSBSIM_JIT=off`` (or without numba) ``fn`` itself is returned:
    the same body runs as plain Python.

    ``@kernel(inline=True)`` marks a thin glue kernel whose body numba inlines into the kernels
    that call it instead of compiling it on its own: every compiled kernel re-optimises and emits
    the machine code of all the kernels below it, so a glue level between an entry and the large
    laws it calls costs as much compile time as the laws themselves. Called from Python it is
    compiled as any kernel.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    if _numba is None:
        return fn
    inlining = "always" if inline else "never"
    options = {"nopython": True, "nogil": True, "error_model": "numpy", "inline": inlining}
    # what other kernels call: no Python wrapper (nor C-callback wrapper), cached under its own name
    inner_fn = _renamed(fn, "__in_kernels")
    inner = _Kernel(py_func=inner_fn, locals={}, targetoptions={**options, **_NO_WRAPPERS})
    inner.enable_caching()
    outer = _Kernel(py_func=fn, locals={}, targetoptions={**options, "no_cfunc_wrapper": True})
    outer.enable_caching()
    outer._in_kernels = inner
    return outer
