"""Tidy CSV flight log from one column schema, written incrementally.

One row per member per logged tick; SI units in the column names; the
``member`` column holds the member's mission name. The header and every row
come from one :class:`LogSchema` (ordered groups of columns), so a column
exists only if the simulation declared it, and rows are filled by group name,
never by position arithmetic.

Durability: rows are collected in a preallocated block and appended to the
file when the block is full *or* one second of wall time has passed since the
last write, so a hard kill (SIGKILL) loses at most about a second. Each write
is whole lines; a kill in the middle of a write can leave at most one torn
line at the end of the file, which :func:`read_log` drops (and reports).
"""

from __future__ import annotations

import io
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from uav_jsbsim.sim import _jit_csv

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["CsvLogger", "LogSchema", "read_log"]


@dataclass
class LogSchema:
    """Ordered groups of columns; ``t_s`` and ``member`` always come first.

    ``add(group, names)`` declares a group; :meth:`slice` gives its columns in
    a row block (the numeric block has ``t_s`` at 0 and the member index at 1).
    """

    groups: dict[str, list[str]] = field(default_factory=dict)
    #: group -> its columns' slice, filled on first use (the loop asks for them at every logged row)
    _slices: dict[str, slice] = field(default_factory=dict, repr=False, compare=False)

    def add(self, group: str, names: Sequence[str]) -> None:
        if group in self.groups:
            raise ValueError(f"log group {group!r} declared twice")
        names = list(names)
        taken = set(self.columns)
        dup = [n for n in names if n in taken]
        if dup:
            raise ValueError(f"log columns declared twice: {dup}")
        self.groups[group] = names
        self._slices.clear()

    @property
    def columns(self) -> list[str]:
        return ["t_s", "member", *(c for names in self.groups.values() for c in names)]

    def has(self, group: str) -> bool:
        return group in self.groups

    def slice(self, group: str) -> slice:
        if not self._slices:  # every group's slice, after the last add
            start = 2
            for g, names in self.groups.items():
                self._slices[g] = slice(start, start + len(names))
                start += len(names)
        return self._slices[group]


class CsvLogger:
    """Append-only tidy CSV.

    Parameters
    ----------
    path : file to write (created; must not exist, the output folder is fresh)
    schema : the columns
    member_names : names written in the ``member`` column (index -> name)
    flush_rows : rows kept in memory at most before they are appended
    flush_interval_s : wall time after which buffered rows are appended anyway
    stream : write here instead of opening ``path`` (tests inject failing streams)
    """

    def __init__(
        self,
        path: str | Path,
        schema: LogSchema,
        member_names: Sequence[str],
        *,
        flush_rows: int = 2000,
        flush_interval_s: float = 1.0,
        stream: TextIO | None = None,
    ) -> None:
        self.path = Path(path)
        self.schema = schema
        self.columns = schema.columns
        self._names = [str(n) for n in member_names]
        #: the names as UTF-8 bytes for the compiled formatter, and its reusable output buffers
        self._names_u8, self._names_len = _jit_csv.encode_names(self._names)
        self._scratch: list[np.ndarray] = []
        self._buf = np.empty((max(flush_rows, len(self._names)), len(self.columns)))
        self._n = 0
        self.rows_written = 0
        self._interval = flush_interval_s
        self._fh = stream if stream is not None else self.path.open("x", newline="")
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()
        self._last_write = time.monotonic()

    def block(self, n_rows: int) -> np.ndarray:
        """A view of the next ``n_rows`` rows to fill in place (no allocation)."""
        if self._n + n_rows > self._buf.shape[0] or time.monotonic() - self._last_write >= self._interval:
            self.flush()
        view = self._buf[self._n : self._n + n_rows]
        self._n += n_rows
        return view

    def flush(self) -> None:
        """Append the buffered rows (whole lines, one write) and flush the file.

        Every cell is written as Python's ``'%.10g' % v`` (integers such as status and indices stay
        integral, positions keep 1e-6 m) and the member index as the member's name, by one kernel
        call (:func:`uav_jsbsim.sim._jit_csv.format_rows`).
        """
        self._last_write = time.monotonic()
        if self._n == 0 or self._fh.closed:
            return
        rows = self._buf[: self._n]
        n = rows.shape[0]
        self._n = 0  # rows are gone from the buffer even if the write fails: never written twice
        text = _jit_csv.format_rows(rows, self._names_u8, self._names_len, self._scratch)
        self._fh.write(text)
        self._fh.flush()
        self.rows_written += n

    def close(self) -> None:
        if not self._fh.closed:
            try:
                self.flush()
            finally:
                self._fh.close()


def read_log(path: str | Path) -> tuple[pd.DataFrame, int]:
    """Read a run's ``log.csv``; returns the table and the number of torn lines dropped (0 or 1).

    A line counts as torn when the file does not end with a newline (the
    process was killed while writing it).
    """
    import pandas as pd  # here, not at the top: every run and its compiling process import this module

    path = Path(path)
    text = path.read_text()
    torn = 0
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        torn = 1
    if not text.strip():
        return pd.DataFrame(), torn
    df = pd.read_csv(io.StringIO(text), dtype={"member": str})
    return df, torn
