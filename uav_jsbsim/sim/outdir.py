"""Output folders: a run owns its ``--out`` folder while it writes there.

Rules (each refused with one clear message, before anything flies):

* the path must be given (not ``""``), must not be a file or lie under a file,
  and must be writable (a probe file is written and removed);
* a folder that another run is writing into is locked (``fcntl.flock`` on
  ``.uav-jsbsim.lock``; the kernel drops the lock when that process dies, even
  by SIGKILL, so a stale lock never blocks a later run);
* a non-empty folder is refused unless ``overwrite=True``, and only a folder
  that an earlier run wrote (it holds the ``.uav-jsbsim-run`` marker) is
  cleared, so old and new outputs are never mixed and a mistyped
  ``--out ~`` cannot delete anything that is not a run's output.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import time
from pathlib import Path

from uav_jsbsim.errors import UserError

__all__ = ["LOCK_NAME", "MARKER_NAME", "OutDir", "OutDirError", "claim_out_dir"]

LOCK_NAME = ".uav-jsbsim.lock"
MARKER_NAME = ".uav-jsbsim-run"


class OutDirError(UserError):
    """An output folder that cannot be used."""


class OutDir:
    """A claimed output folder; release it with :meth:`release` (or use it as a context manager)."""

    def __init__(self, path: Path, lock_fd: int | None) -> None:
        self.path = path
        self._lock_fd: int | None = lock_fd

    def release(self) -> None:
        """Drop the lock (the lock file stays; it is harmless and reused)."""
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
                os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> OutDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __fspath__(self) -> str:
        return str(self.path)


def _check_path(raw: str | os.PathLike[str], option: str) -> Path:
    if str(raw).strip() == "":
        raise OutDirError(f"{option} is empty; give a folder for the outputs, e.g. {option} runs/my_run")
    path = Path(raw).expanduser()
    if path.exists() and not path.is_dir():
        raise OutDirError(f"{option} {path} is a file, not a folder; give a folder path")
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutDirError(f"{option} {path}: {parent} is a file, so no folder can be made under it")
            break
    return path


def claim_out_dir(
    raw: str | os.PathLike[str], *, overwrite: bool = False, option: str = "--out", command: str = ""
) -> OutDir:
    """Create (if needed), check, lock and, with ``overwrite``, clear an output folder.

    Raises
    ------
    OutDirError
        For every rule of the module docstring; the message names the folder and the fix.
    """
    path = _check_path(raw, option)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutDirError(f"{option} {path}: cannot create the folder ({exc.strerror or exc})") from None
    try:
        fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise OutDirError(
            f"{option} {path}: not writable ({exc.strerror or exc}); pick another folder"
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        owner = _marker(path).get("pid", "?")
        raise OutDirError(
            f"{option} {path} is in use by another run (pid {owner}); wait for it or pick another folder"
        ) from None
    try:
        _probe(path, option)
        others = [p for p in path.iterdir() if p.name != LOCK_NAME]
        if others:
            if not overwrite:
                raise OutDirError(
                    f"{option} {path} is not empty ({len(others)} entries); "
                    "pick a new folder or add --overwrite"
                )
            if not (path / MARKER_NAME).is_file():
                raise OutDirError(
                    f"{option} {path} holds files that no uav-jsbsim run wrote; --overwrite only clears a "
                    "run folder: pick a new or empty folder"
                )
            for p in others:
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
        _write_marker(path, command)
    except OutDirError:
        os.close(fd)
        raise
    except OSError as exc:
        os.close(fd)
        raise OutDirError(f"{option} {path}: {exc.strerror or exc}") from None
    return OutDir(path, fd)


def _probe(path: Path, option: str) -> None:
    probe = path / f".probe-{os.getpid()}"
    try:
        with probe.open("wb") as fh:
            fh.write(b"x" * 4096)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise OutDirError(
            f"{option} {path}: cannot write there ({exc.strerror or exc}); free space or pick another folder"
        ) from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()


def _write_marker(path: Path, command: str) -> None:
    info = {"pid": os.getpid(), "started_unix_s": time.time(), "command": command}
    (path / MARKER_NAME).write_text(json.dumps(info) + "\n")


def _marker(path: Path) -> dict:
    try:
        return json.loads((path / MARKER_NAME).read_text())
    except (OSError, ValueError):
        return {}
