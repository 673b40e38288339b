"""Fuzz the trim/modes/crosscheck command line with bad input, in-process.

For every bad argument set: no exception escapes ``main`` (argparse's SystemExit(2)
aside), the exit code is 2, stderr holds exactly one line and it names the
option or field at fault, stdout stays empty, and nothing flew: a probe makes
any trim, any backend step and any crosscheck output folder fail the example.
Inputs CSVs and aircraft files are generated in temporary folders.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import tempfile
from pathlib import Path
from unittest import mock

import pytest
from aircraft_cases import BAD_AIRCRAFT, GOOD, JSBSIM_ONLY, make_root
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from uav_jsbsim.analysis.crosscheck import DT_RANGE_S, MAX_STEPS
from uav_jsbsim.analysis.trim import TRIM_AIRSPEED_RANGE_M_S
from uav_jsbsim.cli import build_parser, main
from uav_jsbsim.model.atmosphere import ALTITUDE_RANGE_M, TEMPERATURE_OFFSET_RANGE_K

# No wall-clock deadline (tests never assert times); few examples, so the module stays fast; the
# same examples on every run (CI is deterministic). UAV_JSBSIM_FUZZ_EXAMPLES=400 explores more, at random.
_EXAMPLES = os.environ.get("UAV_JSBSIM_FUZZ_EXAMPLES")
FUZZ = settings(
    max_examples=int(_EXAMPLES or 40),
    deadline=None,
    derandomize=_EXAMPLES is None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
COMMANDS = ("trim", "modes", "crosscheck")


class Flew(BaseException):  # not an Exception: the CLI's internal-error guard must not swallow it
    """Something was trimmed or stepped: a bad input got past validation."""


def _flew(*_a, **_k):
    raise Flew("a bad input reached the models (trim or step)")


@contextlib.contextmanager
def nothing_flies():
    with (
        mock.patch("uav_jsbsim.analysis.trim.least_squares", _flew),
        mock.patch("uav_jsbsim.backends.jsbsim_backend.JSBSimBackend.step", _flew),
        mock.patch("uav_jsbsim.backends.twin_backend.TwinBackend.step", _flew),
    ):
        yield


def refused(argv: list[str], *fragments: str, env: dict[str, str] | None = None) -> str:
    """Run ``main(argv)``; assert one refusal line on stderr holding every fragment; return it."""
    out, err = io.StringIO(), io.StringIO()
    with (
        tempfile.TemporaryDirectory() as tmp,
        mock.patch.dict(os.environ, env or {}),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        nothing_flies(),
    ):
        target = Path(tmp) / "out"
        full = [*argv, "--out", str(target)] if argv and argv[0] == "crosscheck" else list(argv)
        try:
            code = main(full)
        except SystemExit as exc:  # argparse
            code = exc.code
        assert not target.exists(), f"{full}: wrote outputs"
    lines = err.getvalue().strip().splitlines()
    assert code == 2, (full, code, err.getvalue())
    assert len(lines) == 1, (full, err.getvalue())
    assert out.getvalue() == "", (full, out.getvalue())
    for f in fragments:
        assert f in lines[0], (full, f, lines[0])
    assert "Traceback" not in lines[0]
    return lines[0]


# --- numbers -------------------------------------------------------------------------------

BAD_NUMBER_TEXT = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "+inf",
    "1e999",
    "",
    "abc",
    "0x10",
    "1,5",
    "½",
    "--",
    " ",
    "1e",
]
RANGES = {
    "--airspeed": TRIM_AIRSPEED_RANGE_M_S,
    "--altitude": ALTITUDE_RANGE_M,
    "--temperature-offset": TEMPERATURE_OFFSET_RANGE_K,
}


def _outside(lo: float, hi: float):
    below = st.floats(max_value=lo, exclude_max=True, allow_nan=False)
    above = st.floats(min_value=hi, exclude_min=True, allow_nan=False)
    return (below | above).map(repr)


def _in_range(text: str, lo: float, hi: float) -> bool:
    try:
        return lo <= float(text) <= hi
    except ValueError:
        return False


@FUZZ
@given(
    command=st.sampled_from(COMMANDS),
    option=st.sampled_from(sorted(RANGES)),
    data=st.data(),
)
def test_flight_condition_numbers(command, option, data):
    lo, hi = RANGES[option]
    text = data.draw(st.sampled_from(BAD_NUMBER_TEXT) | _outside(lo, hi) | st.text(max_size=12))
    assume(not _in_range(text, lo, hi) and "\x00" not in text)
    refused([command, f"{option}={text}", "--json"], f"argument {option}: ")


@FUZZ
@given(data=st.data())
def test_crosscheck_time_base(data):
    kind = data.draw(st.sampled_from(["dt", "duration_text", "duration_steps", "tolerance"]))
    if kind == "dt":
        text = data.draw(st.sampled_from(BAD_NUMBER_TEXT) | _outside(*DT_RANGE_S))
        assume(not _in_range(text, *DT_RANGE_S))
        refused(["crosscheck", f"--dt={text}"], "argument --dt: ")
    elif kind == "duration_text":
        text = data.draw(st.sampled_from(BAD_NUMBER_TEXT) | st.floats(max_value=0.0).map(repr))
        refused(["crosscheck", f"--duration={text}"], "argument --duration: ")
    elif kind == "duration_steps":
        dt = data.draw(st.sampled_from([1e-4, 0.001, 0.005, 0.01, 0.05]))
        n = data.draw(st.sampled_from([0.0, 0.2, 0.49]) | st.floats(MAX_STEPS + 1, 1e12))
        refused(["crosscheck", f"--duration={n * dt!r}", f"--dt={dt!r}"], "--duration")
    else:
        option = data.draw(st.sampled_from(["--tol-position", "--tol-airspeed", "--tol-angle", "--tol-rate"]))
        text = data.draw(st.sampled_from(["0", "-1", "nan", "inf", "x", ""]))
        refused(["crosscheck", f"{option}={text}"], f"argument {option}: must be a ")


def test_duration_that_is_not_a_whole_number_of_steps():
    refused(
        ["crosscheck", "--duration", "1", "--dt", "0.003"], "--duration 1 s is not a whole number of --dt"
    )


# --- names ---------------------------------------------------------------------------------


def _options() -> set[str]:
    parser = build_parser()
    subs = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {o for name in COMMANDS for a in subs.choices[name]._actions for o in a.option_strings}


OPTIONS = sorted(o for o in _options() if len(o) >= 4)


@FUZZ
@given(command=st.sampled_from(COMMANDS), option=st.sampled_from(OPTIONS), data=st.data())
def test_misspelt_options(command, option, data):
    i = data.draw(st.integers(2, len(option) - 1))
    op = data.draw(st.sampled_from(["drop", "double", "swap", "upper", "append"]))
    body = {
        "drop": option[:i] + option[i + 1 :],
        "double": option[:i] + option[i] + option[i:],
        "swap": option[: i - 1] + option[i] + option[i - 1] + option[i + 1 :] if i > 2 else option + "x",
        "upper": option[:i] + option[i:].upper(),
        "append": option + data.draw(st.sampled_from(["s", "_", "-x", "2"])),
    }[op]
    # argparse takes an unambiguous prefix of an option for the option: that is honoured, not ignored.
    assume(not any(o.startswith(body) for o in OPTIONS) and body != option)
    refused([command, body, "1"], "unrecognized arguments", body)


@FUZZ
@given(word=st.text(min_size=1, max_size=12))
def test_misspelt_commands(word):
    assume(word not in (*COMMANDS, "run", "reproduce") and not word.startswith("-") and "\x00" not in word)
    refused([word], "invalid choice")


@FUZZ
@given(command=st.sampled_from(COMMANDS), name=st.text(min_size=1, max_size=20))
def test_unknown_aircraft_names(command, name):
    assume(name != "aerosonde" and "\x00" not in name and not name.startswith("-") and name.strip() == name)
    line = refused([command, f"--aircraft={name}"], "--aircraft")
    assert "Known aircraft: aerosonde" in line or "does not exist" in line


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["trim", "--backend", "JSBSim"], "argument --backend: invalid choice: 'JSBSim'"),
        (["trim", "--earth", "moon"], "argument --earth: invalid choice: 'moon'"),
        (["modes", "--json=yes"], "argument --json: ignored explicit argument 'yes'"),
        (["trim", "--backend", "twin", "--earth", "flat"], "--earth applies to the JSBSim backend only"),
        (["crosscheck", "--backend", "twin"], "unrecognized arguments: --backend twin"),
        (["crosscheck", "--inputs"], "argument --inputs: expected one argument"),
        (["trim", "--airspeed"], "argument --airspeed: expected one argument"),
        (["crosscheck", "--inputs", "/nonexistent/in.csv"], "inputs file /nonexistent/in.csv does not exist"),
        ([], "the following arguments are required: COMMAND"),
    ],
)
def test_fixed_bad_combinations(argv, fragment):
    refused(argv, fragment)


def test_crosscheck_without_out_is_refused():
    with contextlib.redirect_stderr(io.StringIO()) as err, pytest.raises(SystemExit) as info:
        main(["crosscheck"])
    assert info.value.code == 2 and "the following arguments are required: --out" in err.getvalue()


# --- inputs files ----------------------------------------------------------------------------

COLS = ["t_s", "aileron_rad", "elevator_rad", "rudder_rad", "throttle"]


def _valid_rows(n: int) -> list[list[float]]:
    return [[0.5 * k, 0.0, -0.16, 0.0, 0.68] for k in range(n)]


DEFECTS = {
    # name: (function(rows, header, draw) -> (header, rows), fragment)
    "drop column": "lacks column(s)",
    "extra column": "has unknown column(s)",
    "renamed column": "lacks column(s)",
    "text cell": "has a missing, NaN, infinite or non-numeric value",
    "nan cell": "has a missing, NaN, infinite or non-numeric value",
    "inf cell": "has a missing, NaN, infinite or non-numeric value",
    "empty cell": "has a missing, NaN, infinite or non-numeric value",
    "surface beyond limits": "outside the aircraft's limits",
    "throttle beyond limits": "throttle=",
    "time not increasing": "t_s must be strictly increasing",
    "negative start": "t_s starts at",
    "starts after the run": "after the run ends",
    "header only": "has a header but no rows",
    "empty": "is empty",
    "not UTF-8": "is not UTF-8 text",
}


@FUZZ
@given(defect=st.sampled_from(sorted(DEFECTS)), n=st.integers(1, 6), data=st.data())
def test_bad_inputs_csv(defect, n, data, tmp_path_factory):
    header, rows = list(COLS), _valid_rows(n)
    r = data.draw(st.integers(0, n - 1))
    c = data.draw(st.integers(0, len(COLS) - 1))
    raw: bytes | None = None
    if defect == "drop column":
        del header[c]
        for row in rows:
            del row[c]
    elif defect == "extra column":
        header.append(data.draw(st.sampled_from(["flaps", "t", "Throttle", "x y"])))
        for row in rows:
            row.append(0.0)
    elif defect == "renamed column":
        header[c] = header[c].upper()
    elif defect in ("text cell", "nan cell", "inf cell", "empty cell"):
        rows[r][c] = {"text cell": data.draw(st.sampled_from(["abc", "1..2", "true", "0x1"])),
                      "nan cell": "nan", "inf cell": data.draw(st.sampled_from(["inf", "-inf", "1e999"])),
                      "empty cell": ""}[defect]  # fmt: skip
    elif defect == "surface beyond limits":
        c = data.draw(st.integers(1, 3))
        rows[r][c] = data.draw(st.floats(0.53, 1e300) | st.floats(-1e300, -0.53)) * 1.0
    elif defect == "throttle beyond limits":
        rows[r][4] = data.draw(st.floats(1.0001, 1e300) | st.floats(-1e300, -0.0001))
    elif defect == "time not increasing":
        assume(n >= 2)
        rows[r][0] = rows[r - 1][0] if r > 0 else rows[1][0] + data.draw(st.floats(0, 10))
    elif defect == "negative start":
        rows[0][0] = -data.draw(st.floats(1e-6, 1e6))
    elif defect == "starts after the run":
        for k, row in enumerate(rows):
            row[0] = 20.0 + k  # the default --duration is 20 s
    elif defect == "header only":
        rows = []
    elif defect == "empty":
        raw = b""
    elif defect == "not UTF-8":
        raw = (",".join(COLS) + "\n0,0,0,0,0.5 # \xe9\n").encode("latin-1")
    if raw is None:
        text = ",".join(header) + "\n" + "".join(",".join(str(v) for v in row) + "\n" for row in rows)
        raw = text.encode()
    f = tmp_path_factory.mktemp("csv") / "in.csv"
    f.write_bytes(raw)
    refused(["crosscheck", "--inputs", str(f)], "inputs file", str(f), DEFECTS[defect])


@FUZZ
@given(blob=st.binary(max_size=300))
def test_random_bytes_as_inputs_csv(blob, tmp_path_factory):
    f = tmp_path_factory.mktemp("csv") / "in.csv"
    f.write_bytes(blob)
    refused(["crosscheck", "--inputs", str(f)], "inputs file", str(f))


# --- aircraft files ----------------------------------------------------------------------------


# JSBSim-only failures (the twin does not run the file's functions) are not flown on the twin.
_AIRCRAFT_CASES = [(c, b) for c in sorted(BAD_AIRCRAFT) for b in ("jsbsim", "twin")
                   if not (b == "twin" and c in JSBSIM_ONLY)]  # fmt: skip


@pytest.mark.parametrize(("case", "backend"), _AIRCRAFT_CASES)
def test_broken_aircraft_files(case, backend, tmp_path):
    content, fragment = BAD_AIRCRAFT[case]
    root = make_root(tmp_path, content)
    refused(["trim", "--backend", backend, "--aircraft", "broken"], "--aircraft broken", fragment,
            env={"UAV_JSBSIM_ROOT": str(root)})  # fmt: skip


# Every number the parser reads: coefficients, mass and geometry, control limits.
_NUMBERS = list(
    re.finditer(
        rb'<property value="([^"]+)">(?:aero/coef|propulsion)/'
        rb"|<(?:ixx|iyy|izz|ixz|emptywt|wingarea|wingspan|chord) unit=\"[^\"]+\">\s*([^<\s]+)\s*<"
        rb"|<(?:min|max)>\s*([^<\s]+)\s*</",
        GOOD,
    )
)
NOT_NUMBERS = ["", "abc", "nan", "inf", "-inf", "1e999", "1,5", "0x1p3", "--1", "1.2.3"]


@FUZZ
@given(k=st.integers(0, len(_NUMBERS) - 1), bad=st.sampled_from(NOT_NUMBERS),
       command=st.sampled_from(COMMANDS), backend=st.sampled_from(["jsbsim", "twin"]))  # fmt: skip
def test_aircraft_file_with_a_number_replaced(k, bad, command, backend, tmp_path_factory):
    m = _NUMBERS[k]
    group = next(g for g in (1, 2, 3) if m.group(g) is not None)
    content = GOOD[: m.start(group)] + bad.encode() + GOOD[m.end(group) :]
    root = make_root(tmp_path_factory.mktemp("root"), content)
    argv = [command, "--aircraft", "broken"] + (["--backend", backend] if command != "crosscheck" else [])
    line = refused(argv, "--aircraft broken", "broken.xml", env={"UAV_JSBSIM_ROOT": str(root)})
    assert any(w in line for w in ("not a number", "is '", "missing <")), line


@FUZZ
@given(cut=st.integers(0, GOOD.rindex(b"</fdm_config>")), backend=st.sampled_from(["jsbsim", "twin"]))
def test_truncated_aircraft_file(cut, backend, tmp_path_factory):
    root = make_root(tmp_path_factory.mktemp("root"), GOOD[:cut])
    argv = ["trim", "--backend", backend, "--aircraft", "broken"]
    refused(argv, "--aircraft broken", "not well-formed XML", env={"UAV_JSBSIM_ROOT": str(root)})


def test_root_without_aircraft_folder(tmp_path):
    refused(["trim"], "UAV_JSBSIM_ROOT", env={"UAV_JSBSIM_ROOT": str(tmp_path)})


def test_the_probe_lets_a_good_file_fly(tmp_path):
    # The harness is not rigged: the same call with a good file and no probe succeeds.
    root = make_root(tmp_path, GOOD)
    with (
        mock.patch.dict(os.environ, {"UAV_JSBSIM_ROOT": str(root)}),
        contextlib.redirect_stdout(io.StringIO()),
    ):
        assert main(["trim", "--aircraft", "broken", "--backend", "twin", "--json"]) == 0
    with pytest.raises(Flew), nothing_flies(), mock.patch.dict(os.environ, {"UAV_JSBSIM_ROOT": str(root)}):
        main(["trim", "--aircraft", "broken", "--backend", "twin"])
