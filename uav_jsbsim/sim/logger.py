"""Tidy CSV flight log, written incrementally.

One row per member per logged step; SI units in the column names. Rows are
collected in a preallocated block and appended to the file every
``flush_rows`` rows, so an interrupted run keeps everything up to the last
block, and :meth:`CsvLogger.close` (called from ``finally``) writes the rest.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np


class CsvLogger:
    """Append-only tidy CSV.

    Parameters
    ----------
    path : file to write (truncated)
    columns : column names, fixed for the run
    flush_rows : rows kept in memory before they are appended to the file
    """

    def __init__(self, path: str | Path, columns: list[str], *, flush_rows: int = 2000) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self._buf = np.empty((flush_rows, len(self.columns)))
        self._n = 0
        self.rows_written = 0
        self._fh = self.path.open("w", newline="")
        self._fh.write(",".join(self.columns) + "\n")
        self._fh.flush()

    def column_index(self, name: str) -> int:
        return self._index[name]

    def block(self, n_rows: int) -> np.ndarray:
        """A view of the next ``n_rows`` rows to fill in place (no allocation)."""
        if self._n + n_rows > self._buf.shape[0]:
            self.flush()
        view = self._buf[self._n : self._n + n_rows]
        self._n += n_rows
        return view

    def flush(self) -> None:
        if self._n == 0 or self._fh.closed:
            return
        s = io.StringIO()
        # %.10g keeps integers (member, status) integral and positions to 1e-6 m.
        np.savetxt(s, self._buf[: self._n], fmt="%.10g", delimiter=",")
        self._fh.write(s.getvalue())
        self._fh.flush()
        self.rows_written += self._n
        self._n = 0

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()

    def __enter__(self) -> CsvLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
