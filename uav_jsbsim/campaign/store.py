"""A campaign's output folder: runs.csv appended as runs finish, the spec it belongs to, resume.

Layout of ``DIR``::

    spec.json      the resolved campaign spec (what --resume compares)
    runs.csv       one row per finished run; appended and flushed as each finishes,
                   rewritten in run order when the campaign ends (or is interrupted)
    campaign.json  the spec, counts per status, aggregates (written at the end)
    report.md      the report, with figures/*.png
    runs/run_NNNNN/   logs of the runs kept (keep_logs)

Only one campaign writes into a folder at a time (an ``flock`` on
``DIR/.campaign.lock``, dropped by the kernel even if the process is killed).
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uav_jsbsim.campaign.rows import is_result
from uav_jsbsim.campaign.spec import CampaignSpecError
from uav_jsbsim.sim.outdir import OutDir

SPEC_FILE = "spec.json"
RUNS_FILE = "runs.csv"
LOCK_FILE = ".campaign.lock"
#: Resolved-spec keys that say where the files were, not what they hold: ignored by --resume.
_WHERE = ("source", "mission")


def format_value(v: Any) -> str:
    """A CSV cell: floats round-trip exactly (``repr``), missing values are empty, lists are JSON."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, int | str):
        return str(v)
    return json.dumps(v)


#: stands in for a key one of two dicts lacks (it differs from any value)
_MISSING = object()


def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    """Where two JSON trees first differ (keys in sorted order), None where they are equal."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = sorted(set(a) | set(b), key=str)
        subs = [(f"{path}.{k}" if path else str(k), a.get(k, _MISSING), b.get(k, _MISSING)) for k in keys]
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return path or "(list length)"
        subs = [(f"{path}[{i}]", x, y) for i, (x, y) in enumerate(zip(a, b, strict=True))]
    else:
        return None if a == b else (path or "(value)")
    return next((d for sub, x, y in subs if (d := _first_difference(x, y, sub)) is not None), None)


class RunStore:
    """Owns ``DIR``: checks it, appends rows, knows which runs are done."""

    def __init__(self, out_dir: Path, columns: Sequence[str], spec: dict, *, resume: bool) -> None:
        self.dir = Path(out_dir)
        self.columns = list(columns)
        # Compared after a JSON round trip (tuples become lists, as in the stored file).
        self.spec = json.loads(json.dumps(spec, default=str))
        #: the folder's lock, released by close (the same flock as a run's --out)
        self._held = OutDir(self.dir, None)
        self._file: io.TextIOWrapper | None = None
        self._writer = None
        self.done: dict[int, str] = {}
        self._open(resume)

    # -- opening
    def _open(self, resume: bool) -> None:
        d = self.dir
        if d.exists() and not d.is_dir():
            raise CampaignSpecError(f"--out {d} is a file; give a folder")
        spec_path = d / SPEC_FILE
        if resume:
            if not spec_path.is_file():
                raise CampaignSpecError(
                    f"--resume: {d} holds no campaign ({SPEC_FILE} is missing); drop --resume"
                )
        elif d.is_dir() and any(p.name != LOCK_FILE for p in d.iterdir()):
            if spec_path.is_file():
                raise CampaignSpecError(
                    f"--out {d} already holds a campaign; add --resume to carry on with it, "
                    "or choose another --out"
                )
            raise CampaignSpecError(
                f"--out {d} is not empty and holds no campaign; choose an empty or new folder"
            )
        d.mkdir(parents=True, exist_ok=True)
        self._lock()
        if resume:
            old = json.loads(spec_path.read_text())
            # Where the files are does not matter, what they say does (mission_data is compared).
            diff = _first_difference(
                {k: v for k, v in old.items() if k not in _WHERE},
                {k: v for k, v in self.spec.items() if k not in _WHERE},
            )
            if diff is not None:
                raise CampaignSpecError(
                    f"--resume: the campaign in {d} was started with another spec (it differs at '{diff}'); "
                    "resume with the same file and --set options, or choose another --out"
                )
            self._read_existing()
        else:
            tmp = spec_path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps(self.spec, indent=2, sort_keys=True))
            tmp.replace(spec_path)
        new = not (d / RUNS_FILE).is_file()
        self._file = open(d / RUNS_FILE, "a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file, lineterminator="\n")
        if new:
            self._writer.writerow(self.columns)
            self._file.flush()

    def _lock(self) -> None:
        fd = os.open(self.dir / LOCK_FILE, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise CampaignSpecError(f"--out {self.dir}: another campaign is writing there now") from None
        self._held = OutDir(self.dir, fd)

    def _read_existing(self) -> None:
        path = self.dir / RUNS_FILE
        if not path.is_file():
            return
        raw = path.read_bytes()
        if raw and not raw.endswith(b"\n"):
            # The last row was cut off (the process died while writing it): drop it.
            raw = raw[: raw.rfind(b"\n") + 1]
            path.write_bytes(raw)
        rows = list(csv.reader(io.StringIO(raw.decode("utf-8"))))
        if not rows:
            return
        if rows[0] != self.columns:
            raise CampaignSpecError(
                f"--resume: {path} has other columns than this campaign; it was written by another version"
            )
        status_col = self.columns.index("status")
        kept = [rows[0]]
        for r in rows[1:]:
            if len(r) != len(self.columns):
                continue
            run, status = int(r[0]), r[status_col]
            if is_result(status) and run not in self.done:
                self.done[run] = status
                kept.append(r)
        if len(kept) != len(rows):
            self._rewrite(kept)

    def _rewrite(self, rows: list[list[str]]) -> None:
        path = self.dir / RUNS_FILE
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            csv.writer(f, lineterminator="\n").writerows(rows)
        tmp.replace(path)

    # -- writing
    def append(self, row: dict[str, Any]) -> bool:
        """Append one run's row (flushed); False if that run is already recorded."""
        run = int(row["run"])
        if run in self.done:
            return False
        self._writer.writerow([format_value(row.get(c)) for c in self.columns])
        self._file.flush()
        self.done[run] = str(row["status"])
        return True

    def finish(self) -> Path:
        """Rewrite runs.csv in run order (so it does not depend on which run finished first)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        path = self.dir / RUNS_FILE
        rows = list(csv.reader(io.StringIO(path.read_text(encoding="utf-8"))))
        body = sorted(rows[1:], key=lambda r: int(r[0]))
        self._rewrite([rows[0], *body])
        return path

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        self._held.release()
