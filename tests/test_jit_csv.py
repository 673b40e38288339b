"""The CSV formatter kernel (:mod:`uav_jsbsim.sim._jit_csv`) against Python's ``'%.10g' % v``, bytewise.

Python's ``%`` (C ``printf``) is the independent oracle. Single doubles (any bit
pattern, and values near the rounding and notation boundaries: 10-digit ties,
powers of ten, 1e-4 and 1e10, subnormals, the largest double), whole blocks with
member names, the logger's output and every block of a short run.
"""

from __future__ import annotations

import io
import math
import os
import struct

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uav_jsbsim import kernels
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim import _jit_csv
from uav_jsbsim.sim.logger import CsvLogger, LogSchema
from uav_jsbsim.sim.runner import run_mission

NAMES = ["lead", "f", "wingman-2", "ünïcode", ""]
_U8, _LEN = _jit_csv.encode_names(NAMES)


def python_text(rows: np.ndarray, names=NAMES) -> str:
    """The oracle: Python's ``%`` on each row, the member index (column 1) replaced by its name."""
    fmt = ",".join(["%.10g", "%s", *["%.10g"] * (rows.shape[1] - 2)]) + "\n"
    out = []
    for row in rows.tolist():
        row[1] = names[int(row[1])]
        out.append(fmt % tuple(row))
    return "".join(out)


def fast_text(rows: np.ndarray) -> str:
    return _jit_csv.format_rows(rows, _U8, _LEN, [])


def g10(values) -> list[str]:
    """The kernel's text of each value (one block: column 0 the value, column 1 member 0)."""
    values = np.asarray(values, dtype=np.float64).ravel()
    rows = np.zeros((values.size, 3))
    rows[:, 0] = values
    rows[:, 2] = values[::-1]
    lines = fast_text(rows).splitlines()
    assert len(lines) == values.size
    out = [line.split(",") for line in lines]
    assert all(c[1] == "lead" for c in out)
    assert [c[2] for c in out] == [c[0] for c in out[::-1]]
    return [c[0] for c in out]


def assert_g10(values) -> None:
    values = np.asarray(values, dtype=np.float64).ravel()
    got = g10(values)
    want = ["%.10g" % v for v in values]  # noqa: UP031 - printf's %g is the reference, not str.format
    bad = [(float(v), s, w) for v, s, w in zip(values, got, want, strict=True) if s != w]
    assert not bad, bad[:10]


def _ties(rng: np.random.Generator, n: int) -> np.ndarray:
    """Halfway values between 10-digit decimals (exact ties where representable) and their neighbours."""
    k = rng.integers(10**9, 10**10, n).astype(float)
    scale = 10.0 ** rng.integers(-40, 30, n)
    t = np.concatenate([k + 0.5, (k + 0.5) * scale, (k + 0.5) / 10.0 ** rng.integers(0, 45, n), k * 10 + 5])
    return np.concatenate([t, np.nextafter(t, np.inf), np.nextafter(t, -np.inf)])


SPECIAL = [
    0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 1.0, -1.0, 0.5, 123.0, 1e-4, 0.0001,
    np.nextafter(1e-4, 0), np.nextafter(1e-4, 1), 1e-5, 9.99999999995e-5, 9.9999999995e-5, 1e10,
    np.nextafter(1e10, 0), np.nextafter(1e10, 2e10), 9999999999.0, 9999999999.5, 9999999999.499999,
    12345678905.0, 12345678915.0, 1.0000000005, 0.00012345678905, 0.99999999995, 0.999999999949999,
    1e-13, 1e-14, 1e-35, 1e-36, 1e31, 1e32, 9.999999999999999e31, 5e-324, 2.2250738585072014e-308,
    2.225073858507201e-308, 1.7976931348623157e308, 1e22, 1e23, 2.0**53, 2.0**63, 1.355252716e-21,
]  # fmt: skip


def test_special_values():
    assert_g10(SPECIAL)
    assert_g10(-np.array(SPECIAL))


def test_powers_of_ten_and_their_neighbours():
    p = 10.0 ** np.arange(-320, 309)
    with np.errstate(over="ignore"):
        near = [p, np.nextafter(p, 0), np.nextafter(p, np.inf), 5 * p, 9.9999999995 * p]
    assert_g10(np.concatenate(near))


def test_flight_log_magnitudes_are_formatted_by_the_kernel_itself():
    # Python formats only the cells outside 1e-35 <= |v| < 1e32 (and undecidable near-ties): none here
    rng = np.random.default_rng(3)
    v = rng.choice([-1.0, 1.0], 50_000) * rng.uniform(0.2, 9, 50_000) * 10.0 ** rng.integers(-34, 31, 50_000)
    rows = np.zeros((v.size, 4))
    rows[:, 0] = v
    carry = 9999999999.5 + rng.uniform(0, 0.49, v.size)  # rounds to 1e10: the exponent moves up
    rows[:, 3] = carry * 10.0 ** rng.integers(-40, 21, v.size)
    rows[:, 2] = (rng.integers(10**9, 10**10, v.size) + 0.5) * 10.0 ** rng.integers(-40, 21, v.size)  # ties
    out = np.empty(_jit_csv.buffer_size(*rows.shape, _U8.shape[1]), np.uint8)
    hard_pos, hard_cell = np.empty(rows.size, np.int64), np.empty(rows.size, np.int64)
    n_bytes, n_hard = _jit_csv.format_rows_kernel(rows, _U8, _LEN, out, hard_pos, hard_cell)
    assert n_bytes > 0 and n_hard == 0
    rows[[3, 7], 0] = [1e-300, -1e40]
    n_bytes, n_hard = _jit_csv.format_rows_kernel(rows, _U8, _LEN, out, hard_pos, hard_cell)
    assert n_hard == 2 and list(hard_cell[:2]) == [3 * 4, 7 * 4]


@pytest.mark.parametrize("seed", range(3))
def test_random_bit_patterns_and_ties(seed):
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**64, 20_000, dtype=np.uint64, endpoint=False)
    assert_g10(bits.view(np.float64))
    assert_g10(rng.uniform(-1, 1, 20_000) * 10.0 ** rng.integers(-40, 35, 20_000))
    assert_g10(rng.integers(-(2**40), 2**40, 5_000).astype(float))  # integers (indices, counts)
    assert_g10(_ties(rng, 5_000))


@settings(max_examples=400, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=40))
@example([9999999999.5, 1.0000000005, 0.00012345678905, 5e-324, 1.7976931348623157e308])
def test_hypothesis_any_double(values):
    assert_g10(values)


# doubles whose bit patterns sit next to the tricky ones (ties, notation boundaries), via their int64 bits
_TRICKY = [1.0000000005, 9999999999.5, 0.00012345678905, 1e-4, 1e10, 1e-5, 2.5, 12345678905.0, 1e-35, 1e32]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_TRICKY), st.integers(-1000, 1000), st.integers(-12, 12), st.booleans())
def test_hypothesis_near_tricky_values(base, ulps, decade, negative):
    bits = struct.unpack("<q", struct.pack("<d", base * 10.0**decade))[0] + ulps
    v = struct.unpack("<d", struct.pack("<q", bits))[0]
    assert_g10([-v if negative else v])


@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_blocks_match_the_python_formatter(n):
    rng = np.random.default_rng(n)
    rows = rng.normal(0, 1, (n, 67)) * 10.0 ** rng.integers(-8, 6, (n, 67))
    rows[:, 0] = np.round(rng.uniform(0, 200, n) / 0.005) * 0.005
    rows[:, 1] = rng.integers(0, len(NAMES), n)
    rows[:, 2:5] = rng.uniform(-5000, 5000, (n, 3))  # positions
    rows[rng.random((n, 67)) < 0.1] = np.nan
    rows[:, 1] = rng.integers(0, len(NAMES), n)
    rows[:, 5] = rng.integers(0, 4, n)  # status, indices
    rows[0, 6:12] = [0.0, -0.0, 1e-21, -3e-300, 1e40, math.inf]  # cells left to Python too
    assert fast_text(rows) == python_text(rows)


def test_a_block_with_only_time_and_member():
    rows = np.array([[0.0, 3.0], [1e-7, 0.0]])
    assert fast_text(rows) == python_text(rows) == "0,ünïcode\n1e-07,lead\n"


@pytest.mark.parametrize("index", [-1.0, 5.0, math.nan, math.inf])
def test_a_member_index_that_names_no_member_is_refused(index):
    rows = np.array([[0.0, index, 1.0]])
    with pytest.raises(ValueError, match="member index"):
        fast_text(rows)


def _logger(stream: io.StringIO, flush_rows: int = 100) -> CsvLogger:
    s = LogSchema()
    s.add("v", [f"v{k}" for k in range(65)])
    return CsvLogger("unused.csv", s, NAMES, flush_rows=flush_rows, stream=stream)


def _fill(lg: CsvLogger, rng: np.random.Generator, n_ticks: int, n: int) -> list[np.ndarray]:
    blocks = []
    for k in range(n_ticks):
        b = lg.block(n)
        b[:] = rng.normal(0, 100, b.shape)
        b[:, 0] = k * 0.005
        b[:, 1] = np.arange(n) % len(NAMES)
        blocks.append(b.copy())
    return blocks


def test_the_logger_writes_pythons_text_across_flushes():
    stream = io.StringIO()
    stream.close = lambda: None  # keep the text readable after close()
    lg = _logger(stream, flush_rows=64)  # 200 rows: three full blocks and a rest
    blocks = _fill(lg, np.random.default_rng(7), 40, 5)
    lg.close()
    assert lg.rows_written == 200
    header = ",".join(lg.columns) + "\n"
    assert stream.getvalue() == header + python_text(np.vstack(blocks))


def test_the_kernel_is_compiled():
    # numba is a dependency: CI must test the compiled formatter
    if os.environ.get(kernels.JIT_ENV, "auto") == "off":
        pytest.skip("UAV_JSBSIM_JIT=off: the formatter runs as plain Python in this run")
    assert kernels.COMPILED and hasattr(_jit_csv.format_rows_kernel, "signatures")
    stream = io.StringIO()
    lg = _logger(stream)
    _fill(lg, np.random.default_rng(0), 3, 4)
    lg.flush()
    assert lg.rows_written == 12 and stream.getvalue().count("\n") == 13
    assert len(_jit_csv.format_rows_kernel.signatures) == 1  # one compiled signature for every call


def test_every_block_of_a_short_run_is_pythons_text(tmp_path, monkeypatch):
    # every block the logger formats in a real run (six members, every column family) is checked
    over = ["sim.backend=twin", "logging.plots=false", "sim.duration_s=1.5", "logging.solve_time=false",
            "logging.every_n_steps=2"]  # fmt: skip
    real = _jit_csv.format_rows
    checked = []

    def checking(rows, names, name_len, scratch):
        text = real(rows, names, name_len, scratch)
        decoded = [bytes(names[k, : name_len[k]]).decode() for k in range(len(name_len))]
        assert text == python_text(rows, decoded)
        checked.append(rows.shape[0])
        return text

    monkeypatch.setattr(_jit_csv, "format_rows", checking)
    res = run_mission(load_mission("swarm.toml", over), tmp_path / "run")
    # every logged row went through the check (and the warm-up's one-row block, when compiled)
    assert sum(checked) >= 6 * 151 and (res.out_dir / "log.csv").read_text().count("\n") == 1 + 6 * 151
