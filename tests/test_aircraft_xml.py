"""Broken aircraft files: one clear error naming the file, the element and the fix; never a traceback."""

import pytest
from aircraft_cases import BAD_AIRCRAFT, GOOD, JSBSIM_ONLY, make_root

from uav_jsbsim.cli import main
from uav_jsbsim.model.params import AircraftFileError, load_params

# The one-line CLI refusal of every case, on both backends: tests/test_fuzz_cli_model.py.


@pytest.mark.parametrize("case", sorted(set(BAD_AIRCRAFT) - JSBSIM_ONLY))
def test_parser_refuses_a_broken_file_naming_it(case, tmp_path):
    content, fragment = BAD_AIRCRAFT[case]
    root = make_root(tmp_path, content)
    path = root / "aircraft" / "broken" / "broken.xml"
    with pytest.raises(AircraftFileError) as info:
        load_params(path)
    msg = str(info.value)
    assert fragment in msg and str(path) in msg


def test_a_copy_of_the_good_file_in_a_user_root_flies(tmp_path, monkeypatch, capsys):
    # The fixtures above are broken only where they say: the unmodified copy trims.
    monkeypatch.setenv("UAV_JSBSIM_ROOT", str(make_root(tmp_path, GOOD)))
    assert main(["trim", "--aircraft", "broken", "--json"]) == 0
    assert '"residual"' in capsys.readouterr().out


def test_missing_file_and_folder_are_refused(tmp_path):
    with pytest.raises(AircraftFileError, match="does not exist"):
        load_params(tmp_path / "nope.xml")
    (tmp_path / "dir.xml").mkdir()
    with pytest.raises(AircraftFileError, match="does not exist"):
        load_params(tmp_path / "dir.xml")


def test_unknown_aircraft_lists_the_known_ones(tmp_path, monkeypatch, capsys):
    make_root(tmp_path, GOOD, name="alpha")
    make_root(tmp_path, GOOD, name="beta")
    monkeypatch.setenv("UAV_JSBSIM_ROOT", str(tmp_path))
    for cmd in (["trim"], ["modes"], ["crosscheck", "--out", str(tmp_path / "o")]):
        assert main([*cmd, "--aircraft", "gamma"]) == 2
        err = capsys.readouterr().err
        assert "unknown aircraft 'gamma'" in err and "Known aircraft: alpha, beta" in err
    assert not (tmp_path / "o").exists()  # refused before anything flew or was written
