"""Replay files of a run folder: one format name -> one file (``uav-jsbsim export``, ``logging.export``)."""

from __future__ import annotations

import os
from pathlib import Path

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import EXPORT_FORMATS, Mission
from uav_jsbsim.post.replay import Replay, load_replay

__all__ = ["EXPORT_FORMATS", "default_name", "export_run", "write_exports"]

#: format -> the file name written into the run folder by default
_FILE_NAMES = {
    "acmi": "replay.acmi", "acmi-zip": "replay.zip.acmi", "kml": "replay.kml", "html": "trajectory_3d.html",
}  # fmt: skip


def default_name(fmt: str) -> str:
    """The file a format is written to inside the run folder."""
    return _FILE_NAMES[_check_format(fmt)]


def _check_format(fmt: str) -> str:
    if fmt not in EXPORT_FORMATS:
        raise UserError(f"--format {fmt!r} is not a replay format; use one of {', '.join(EXPORT_FORMATS)}")
    return fmt


def _check_out(path: Path) -> Path:
    """Refuse a target that cannot be written, before the file is built."""
    if path.is_dir():
        raise UserError(f"--out {path} is a folder; give a file name such as {path / 'replay.acmi'}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"--out {path}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UserError(f"--out {path} is not writable; pick another file")
    return path


def _write(replay: Replay, fmt: str, path: Path, reference_time: str | None) -> Path:
    from uav_jsbsim.post.acmi import write_acmi
    from uav_jsbsim.post.html import write_html
    from uav_jsbsim.post.kml import write_kml

    kwargs = {} if reference_time is None else {"reference_time": reference_time}
    try:
        if fmt == "kml":
            return write_kml(replay, path, **kwargs)
        if fmt == "html":
            return write_html(replay, path)
        return write_acmi(replay, path, zipped=fmt == "acmi-zip", **kwargs)
    except OSError as exc:
        raise UserError(f"--out {path}: writing failed ({exc.strerror or exc})") from None


def export_run(
    run_dir: str | Path, fmt: str, out: str | Path | None = None, *, reference_time: str | None = None
) -> Path:
    """Write one replay file of ``run_dir`` (default ``run_dir/<default_name(fmt)>``); returns its path."""
    _check_format(fmt)
    if reference_time is not None:
        _check_time(reference_time)
    path = _check_out(Path(out) if out is not None else Path(run_dir) / default_name(fmt))
    return _write(load_replay(run_dir), fmt, path, reference_time)


def _check_time(text: str) -> None:
    from datetime import datetime

    try:
        datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise UserError(
            f"--start {text!r} is not an ISO 8601 UTC time such as 2024-05-01T09:30:00Z"
        ) from None
    if not text.endswith("Z"):
        raise UserError(f"--start {text!r}: give the time in UTC with a trailing Z, as 2024-05-01T09:30:00Z")


def write_exports(run_dir: Path, mission: Mission) -> list[str]:
    """The mission's ``logging.export`` files in its run folder, whatever the run's ending; their names."""
    formats = mission.logging.export
    if not formats:
        return []
    replay = load_replay(run_dir, mission)
    return [_write(replay, f, run_dir / default_name(f), None).name for f in formats]
