"""A non-editable install finds the aircraft, the planet file and the missions."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_ships_aircraft_and_runs_from_site_packages(tmp_path):
    wheel_dir = tmp_path / "wheel"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", str(wheel_dir)],
        check=True, capture_output=True, timeout=600,
    )  # fmt: skip
    (wheel,) = wheel_dir.glob("uav_jsbsim-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "uav_jsbsim/aircraft/aerosonde/aerosonde.xml" in names
    assert "uav_jsbsim/data/flat_earth.xml" in names
    assert "uav_jsbsim/missions/formation_obstacle.toml" in names
    assert {"uav_jsbsim/cli/__init__.py", "uav_jsbsim/cli/run.py", "uav_jsbsim/kernels/__init__.py"} <= names
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True, capture_output=True, timeout=600,
    )  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(site))
    env.pop("UAV_JSBSIM_ROOT", None)
    code = (
        "import json, uav_jsbsim.paths as p, uav_jsbsim.cli as c;"
        "print(json.dumps({'root': str(p.jsbsim_root()), 'pkg': p.__file__}))"
    )
    r = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True)
    info = json.loads(r.stdout)
    assert info["pkg"].startswith(str(site)) and info["root"].startswith(str(site))
    r = subprocess.run(
        [sys.executable, "-m", "uav_jsbsim", "trim", "--json"], env=env, cwd=tmp_path,
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["residual"] < 1e-8


def test_every_package_folder_is_in_the_explicit_package_list():
    """pyproject.toml lists the packages by hand: a folder left out would be missing from a wheel."""
    import tomllib

    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "uav_jsbsim").rglob("__init__.py")}
    assert found - listed == set()
    assert {"uav_jsbsim.cli", "uav_jsbsim.kernels"} <= listed
