"""Cheaper spellings of two numpy calls the per-tick laws make many times on arrays of a few rows.

Both give exactly the bits of what they replace (``tests/test_fast_paths.py``
checks it); they only skip numpy's Python-level argument handling, which on
arrays of two rows costs more than the arithmetic:

* :func:`clip` is the ufunc behind :func:`numpy.clip` (what ``np.clip`` calls
  after its checks): bounds must be given (no ``None``);
* :func:`norm_rows` is ``np.linalg.norm(a, axis=axis)`` for real arrays, which
  numpy computes as ``sqrt(add.reduce(a * a, axis))``.
"""

from __future__ import annotations

import numpy as np

try:  # numpy >= 2
    from numpy._core.umath import clip as _clip_ufunc
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core.umath import clip as _clip_ufunc

__all__ = ["clip", "norm_rows"]

#: ``np.clip(a, lo, hi[, out=])`` without the wrapper (both bounds required)
clip = _clip_ufunc

_add_reduce = np.add.reduce
_sqrt = np.sqrt


def norm_rows(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """Euclidean norms along ``axis`` of a real array: ``np.linalg.norm(a, axis=axis)``, the same bits."""
    return _sqrt(_add_reduce(a * a, axis=axis))
