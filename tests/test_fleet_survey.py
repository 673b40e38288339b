"""``uav-jsbsim aircraft list``: refusals from the files alone, FGTrim's limits, progress; the flaps.

The flyable rows are checked against JSBSim's own FGTrim at the low end, the middle and the high
end of the listed range; the flaps' shift of the range against FGTrim with and without flaps.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from uav_jsbsim import kernels
from uav_jsbsim.analysis.fleet_survey import CALL_LIMIT_S, TIMED_OUT, run_survey
from uav_jsbsim.backends.fleet import trim_in_place
from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend, create_fdm, fleet_adapter
from uav_jsbsim.errors import TrimError, UserError
from uav_jsbsim.mission import load_mission
from uav_jsbsim.model.aircraft_source import fleet_names, has_flaps, resolve_aircraft, static_refusal
from uav_jsbsim.paths import missions_dir

C172P_MISSION = missions_dir() / "formation_c172p.toml"
FT = 0.3048


@pytest.fixture
def cold_cache(tmp_path, monkeypatch):
    """Empty list and trim-range caches; the compiled kernels where they are."""
    if kernels.CACHE_DIR is not None:
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(kernels.CACHE_DIR.parent))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache"


# --- refused from the files alone ------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("ball", "no engine"),
        ("Shuttle", "no engine"),
        ("weather-balloon", "no engine"),
        ("SGS", "no engine"),  # a glider
        ("ah1s", "rotorcraft"),
        ("X15", "rocket_engine"),
    ],
)
def test_what_the_file_says_is_refused_without_jsbsim(name, why):
    assert why in static_refusal(resolve_aircraft(name))


def test_no_aircraft_the_list_flies_is_refused_by_its_files():
    flyable = ["c172p", "c172r", "c182", "J3Cub", "pa28", "Camel", "Boeing314", "DHC6", "T37", "t6texan2"]
    assert all(static_refusal(resolve_aircraft(n)) is None for n in [*flyable, "c310"])
    # the file alone cannot tell a fly-by-wire law: those are loaded, then refused
    assert static_refusal(resolve_aircraft("paraglider")) is None
    assert len(fleet_names()) > 50


def test_refused_files_never_reach_a_child(cold_cache):
    res = run_survey(["ball", "ah1s", "X15"], workers=1)
    assert [r.flyable for r in res.rows] == [False] * 3 and res.cpu_s == {}
    assert "no engine" in res.rows[0].reason and res.rows[2].engines == ("rocket_engine",)


# --- in the children: FGTrim, its limit, the flyable ranges -----------------------------------


def test_a_runaway_fgtrim_is_listed_as_timed_out_and_flyable_rows_trim_there(cold_cache):
    res = run_survey(["pc7", "J3Cub", "paraglider"], workers=2)
    pc7, cub, para = res.rows
    assert not pc7.flyable and pc7.reason.startswith(TIMED_OUT) and pc7.kind == "table", pc7
    assert res.cpu_s["pc7"] < CALL_LIMIT_S + 2.0  # ended after its first long FGTrim, not after minutes
    assert not para.flyable and "lacks an aileron" in para.reason
    assert cub.flyable and cub.trim_range_m_s == (19.0, 46.0), cub  # docs/fleet.md's table
    b = JSBSimBackend(1, aircraft="J3Cub", earth=EarthOptions(h_ref_m=1000.0))
    lo, hi = cub.trim_range_m_s
    for v in (lo, 0.5 * (lo + hi), hi):  # FGTrim itself, at the listed speeds
        assert b.fleet_trim(v, 0.0).throttle <= 1.0
    # a second list reads the rows back, the timed-out one too (surveyed again with a longer limit)
    again = run_survey(["pc7", "J3Cub"], workers=1)
    assert again.rows == [pc7, cub] and again.cpu_s == {}


def test_cli_list_shows_progress_and_the_table(cold_cache, capsys):
    from uav_jsbsim.cli import main

    assert main(["aircraft", "list", "ball", "ah1s"]) == 0
    out, err = capsys.readouterr()
    assert "[1/2] ball: no" in err and "[2/2] ah1s: no" in err
    rows = [line.split()[0] for line in out.splitlines()[1:]]
    assert rows == ["ball", "ah1s"] and "no engine" in out
    assert main(["aircraft", "list", "ball", "--quiet", "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and '"flyable": false' in out


# --- (c): the file's refusal comes first, whatever the controller ------------------------------


@pytest.mark.parametrize("kind", ["di_mpc", "indi_mpc", "classical_rate"])
def test_ball_cannot_fly_whatever_the_controller(kind, tmp_path, capsys):
    from uav_jsbsim.cli import main

    argv = ["run", str(C172P_MISSION), "--out", str(tmp_path / "r"), "--set", "aircraft.name=ball"]
    assert main([*argv, "--set", f"controller.kind={kind}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'ball' cannot be flown: it has no engine" in err, err
    assert not (tmp_path / "r").exists()


# --- flaps --------------------------------------------------------------------------------------


def _fgtrim_c172p(v_m_s: float, flaps_norm: float) -> bool:
    """FGTrim on a bare c172p at 1000 m, wings level at ``v_m_s``, with the flaps at ``flaps_norm``."""
    src = resolve_aircraft("c172p")
    fleet = fleet_adapter(src)
    fdm = create_fdm(str(src.path), 0.005, EarthOptions(h_ref_m=1000.0))
    fdm["ic/h-sl-ft"], fdm["ic/vt-fps"] = 1000.0 / FT, v_m_s / FT
    fdm.run_ic()
    fleet.start(fdm, flaps_norm)
    try:
        trim_in_place(fdm, fleet)
    except TrimError:
        return False
    return float(fdm["fcs/flap-pos-norm"]) == pytest.approx(flaps_norm)


def test_flaps_lower_the_trimmable_range_as_fgtrim_finds(cold_cache):
    from uav_jsbsim.analysis.envelope import trimmable_airspeed_range

    clean = trimmable_airspeed_range("c172p", 1000.0)
    assert clean == (26.0, 60.0)  # docs/fleet.md's table: today's behaviour by default
    lo, hi = trimmable_airspeed_range("c172p", 1000.0, 0.0, 1.0)
    assert lo < clean[0] - 1.0
    assert _fgtrim_c172p(lo, 1.0) and not _fgtrim_c172p(lo, 0.0)  # JSBSim itself: only with the flaps
    assert _fgtrim_c172p(0.5 * (lo + hi), 1.0)


def test_the_flight_holds_the_missions_flaps():
    import numpy as np

    m = load_mission(C172P_MISSION, ["aircraft.flaps_norm=0.5"])
    assert m.aircraft.flaps_norm == 0.5 and load_mission(C172P_MISSION).aircraft.flaps_norm == 0.0
    assert fleet_adapter(resolve_aircraft("c172p")).flaps_norm == 0.0  # retracted unless asked
    b = JSBSimBackend(2, aircraft="c172p", earth=EarthOptions(h_ref_m=1000.0)).with_flaps(0.5)
    t = b.fleet_trim(40.0, 0.0)
    x0 = np.stack([t.state((0.0, 0.0, 0.0)), t.state((0.0, 100.0, 0.0))])
    u0 = np.tile(t.command(), (2, 1))
    b.reset(x0, u0)
    for _ in range(200):  # 1 s: the flaps stay where the mission put them, the trim holds
        x = b.step(u0)
    assert [float(f["fcs/flap-pos-norm"]) for f in b._fdms] == pytest.approx([0.5, 0.5])
    assert np.all(np.abs(x[:, 2]) < 1.0)


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("aircraft.flaps_norm=1.5", r"aircraft.flaps_norm must be within \[0, 1\]"),
        ("aircraft.flaps_norm=-0.2", r"aircraft.flaps_norm must be within \[0, 1\]"),
        ("aircraft.flaps_norm=nan", "aircraft.flaps_norm must be finite"),
        ('aircraft.flaps_norm="full"', "aircraft.flaps_norm must be a number"),
        ("aircraft.flap_norm=0.5", "unknown key aircraft.flap_norm"),
        ("aircraft.flaps_norm=0.5;aircraft.name=J3Cub", "'J3Cub' has no flaps"),
    ],
)
def test_wrong_flaps_are_refused(override, fragment):
    with pytest.raises(UserError, match=fragment):
        load_mission(C172P_MISSION, override.split(";"))


def test_flaps_on_the_aerosonde_are_refused():
    assert not has_flaps(resolve_aircraft("aerosonde")) and has_flaps(resolve_aircraft("DHC6"))
    with pytest.raises(UserError, match=r"aircraft\.flaps_norm = 0\.5: aircraft 'aerosonde' has no flaps"):
        load_mission(missions_dir() / "formation_obstacle.toml", ["aircraft.flaps_norm=0.5"])


def test_with_a_second_thread_the_children_come_from_a_fork_server(cold_cache):
    """A thread of this process might hold a lock a fork would copy: then a server forks them."""
    import threading

    from uav_jsbsim.analysis.fleet_survey import _context

    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert _context().get_start_method() == "forkserver"
        (row,) = run_survey(["c172p"], workers=1).rows
    finally:
        stop.set()
        other.join()
    assert row.flyable and row.trim_range_m_s == (26.0, 60.0), row  # docs/fleet.md's table
    # a process of one thread (the CLI) forks its children itself; asked in a fresh process, since
    # this one's other tests (Dask, xdist) may have left threads running
    code = "from uav_jsbsim.analysis.fleet_survey import _context; print(_context().get_start_method())"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert out.stdout.split()[-1] == "fork", out


def test_flaps_are_every_members_and_a_member_without_flaps_is_refused():
    mixed = missions_dir() / "mixed_formation.toml"
    with pytest.raises(UserError, match=r"members\[1\]\.aircraft = 'J3Cub'.*'J3Cub' has no flaps"):
        load_mission(mixed, ["members.1.aircraft=J3Cub", "aircraft.flaps_norm=0.5"])
    b = JSBSimBackend(2, aircraft=["c172p", "c182"], earth=EarthOptions(h_ref_m=1000.0)).with_flaps(1.0)
    assert [f.flaps_norm for f in b.member_fleets] == [1.0, 1.0]
