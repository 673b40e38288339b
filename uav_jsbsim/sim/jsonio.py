"""Strict JSON written atomically (summary.json): a leaf module that the runner and the summary share."""

from __future__ import annotations

import json
import os
from enum import Enum
from pathlib import Path

import numpy as np

__all__ = ["write_json_atomic"]


def write_json_atomic(path: Path, obj: dict) -> None:
    """Write JSON through a temporary file and a rename: readers never see half a file."""
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(_finite(obj), indent=2, default=_json_default, allow_nan=False))
    tmp.replace(path)


def _finite(o):
    """NaN and inf become null: summary.json is strict JSON."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite(v) for v in o]
    if isinstance(o, float | np.floating) and not np.isfinite(o):
        return None
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    return o


def _json_default(o):  # (arrays are lists already: _finite)
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Enum):
        return o.value
    raise TypeError(f"not JSON serialisable: {type(o)}")
