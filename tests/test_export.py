"""Replay files (Tacview ACMI 2.2, KML): structure, hand-worked positions, refusals.

The oracles are independent of the exporter: the closed-form geodetic -> ECEF of
the WGS84 ellipsoid written out here (the exporter inverts it iteratively),
the radii of curvature for small offsets, fastkml as a KML parser, and the
ACMI specification's kinds of lines for the reader.
"""

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pandas as pd
import pytest

from uav_jsbsim.cli import main
from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import dump_mission, mission_from_dict
from uav_jsbsim.post.acmi import read_acmi, write_acmi
from uav_jsbsim.post.export import export_run
from uav_jsbsim.post.replay import load_replay

A_M, B_M = 6378137.0, 6356752.314245  # WGS84 semi-axes (NIMA TR8350.2)
E2 = 1.0 - (B_M / A_M) ** 2


def ecef(lat_deg, lon_deg, h_m):
    """Closed-form geodetic -> ECEF (m) on WGS84."""
    la, lo = np.radians(lat_deg), np.radians(lon_deg)
    n = A_M / np.sqrt(1.0 - E2 * np.sin(la) ** 2)
    return np.stack(
        [(n + h_m) * np.cos(la) * np.cos(lo), (n + h_m) * np.cos(la) * np.sin(lo),
         (n * (1 - E2) + h_m) * np.sin(la)], axis=-1,
    )  # fmt: skip


def to_ned(lat_deg, lon_deg, h_m, lat0, lon0, h0):
    """ECEF difference rotated into the local NED frame at (lat0, lon0) (Beard & McLain 2012 app. B)."""
    d = ecef(lat_deg, lon_deg, h_m) - ecef(lat0, lon0, h0)
    la, lo = math.radians(lat0), math.radians(lon0)
    r = np.array([[-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)],
                  [-math.sin(lo), math.cos(lo), 0.0],
                  [-math.cos(la) * math.cos(lo), -math.cos(la) * math.sin(lo), -math.sin(la)]])  # fmt: skip
    return d @ r.T


def mission_dict(earth="flat", lat0=0.0, lon0=0.0, h_ref=1000.0, **logging):
    return {
        "name": "pair",
        "description": "two members, one obstacle",
        "sim": {"backend": "jsbsim", "earth": earth, "lat0_deg": lat0, "lon0_deg": lon0, "h_ref_m": h_ref,
                "duration_s": 3.0},
        "reference": {"kind": "waypoints"},
        "logging": {"plots": False, **logging},
        "members": [
            {"name": "lead", "initial_position_m": [0.0, 0.0, -50.0],
             "waypoints_m": [[2000.0, 300.0, -50.0]]},
            {"name": "wing", "initial_position_m": [0.0, 60.0, -50.0],
             "waypoints_m": [[2000.0, 360.0, -80.0]]},
        ],
        "obstacles": [{"position_m": [1000.0, 150.0, -50.0], "safety_radius_m": 40.0}],
    }  # fmt: skip


def run_folder(tmp_path, rows, **kw):
    """A run folder by hand: mission.toml and a log.csv of the given rows."""
    m = mission_from_dict(mission_dict(**kw))
    (tmp_path / "mission.toml").write_text(dump_mission(m))
    pd.DataFrame(rows).to_csv(tmp_path / "log.csv", index=False)
    return m


def row(t, member, x, y, z, phi=0.0, theta=0.0, psi=0.0):
    return {"t_s": t, "member": member, "x_m": x, "y_m": y, "z_m": z, "phi_rad": phi, "theta_rad": theta,
            "psi_rad": psi, "vt_m_s": 25.0}  # fmt: skip


def flight_rows(n=40):
    """Two members flying a climbing, banking arc over 4 km (angles of both signs, yaw through north)."""
    rows = []
    for k in range(n):
        t = 0.1 * k
        for name, de in (("lead", 0.0), ("wing", 60.0)):
            attitude = {"phi": 0.6 * math.sin(0.3 * k), "theta": -0.2 + 0.01 * k, "psi": -1.0 + 0.07 * k}
            rows.append(row(t, name, 100.0 * k - 300.0, de + 5.0 * k**1.5, -50.0 - 2.0 * k, **attitude))
    return rows


# -- hand-worked positions -------------------------------------------------------------------------
def test_east_offset_on_the_wgs84_equator_is_the_exact_angle(tmp_path):
    # ECEF of the origin at h_ref: (a + h_ref, 0, 0); east is +y, up is +x: the member at NED
    # (0, 1000, -50) is at (a + h_ref + 50, 1000, 0): lon = atan2(1000, a + 1050), lat = 0.
    run_folder(tmp_path, [row(0.0, "lead", 0.0, 1000.0, -50.0), row(0.0, "wing", 0.0, 0.0, -50.0)],
               earth="wgs84")  # fmt: skip
    tr = load_replay(tmp_path).tracks[0]
    assert tr.lon_deg[0] == pytest.approx(math.degrees(math.atan2(1000.0, A_M + 1050.0)), abs=1e-9)
    assert tr.lat_deg[0] == pytest.approx(0.0, abs=1e-9)
    assert tr.alt_m[0] == pytest.approx(math.hypot(A_M + 1050.0, 1000.0) - A_M, abs=1e-4)


def test_small_offsets_at_45_deg_follow_the_radii_of_curvature(tmp_path):
    lat0, lon0, h0 = 45.0, 7.0, 800.0
    s2 = math.sin(math.radians(lat0)) ** 2
    m_m = A_M * (1 - E2) / (1 - E2 * s2) ** 1.5  # meridian radius of curvature
    n_m = A_M / math.sqrt(1 - E2 * s2)  # prime vertical radius of curvature
    # one offset each (a north and an east offset together have a cross term of ~1.6e-8 deg)
    run_folder(tmp_path, [row(0.0, "lead", 100.0, 0.0, -30.0), row(0.0, "wing", 0.0, -80.0, -50.0)],
               earth="flat", lat0=lat0, lon0=lon0, h_ref=h0)  # fmt: skip
    north, east = load_replay(tmp_path).tracks
    assert north.lat_deg[0] == pytest.approx(lat0 + math.degrees(100.0 / (m_m + h0)), abs=1e-8)
    assert north.lon_deg[0] == pytest.approx(lon0, abs=1e-12)
    assert east.lon_deg[0] == pytest.approx(
        lon0 + math.degrees(-80.0 / ((n_m + h0) * math.cos(math.radians(lat0)))), abs=1e-8
    )
    assert east.lat_deg[0] == pytest.approx(lat0, abs=1e-8)  # the tangent plane's drop: 6e-9 deg
    assert north.alt_m[0] == pytest.approx(h0 + 30.0, abs=1e-9)  # the flat earth: the altitude as flown


def test_longitude_beyond_180_is_wrapped(tmp_path):
    run_folder(tmp_path, [row(0.0, "lead", 0.0, 0.0, -50.0), row(0.0, "wing", 0.0, 60.0, -50.0)],
               lat0=0.0, lon0=359.0)  # fmt: skip
    assert load_replay(tmp_path).tracks[0].lon_deg[0] == pytest.approx(-1.0, abs=1e-9)


# -- ACMI ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("earth", ["flat", "wgs84"])
def test_acmi_matches_the_log_within_half_a_metre_and_a_hundredth_of_a_radian(tmp_path, earth):
    lat0, lon0, h0 = 47.4, 8.5, 500.0
    rows = flight_rows()
    run_folder(tmp_path, rows, earth=earth, lat0=lat0, lon0=lon0, h_ref=h0)
    path = export_run(tmp_path, "acmi")
    text = path.read_text()
    lines = text.splitlines()
    assert lines[:3] == [
        "FileType=text/acmi/tacview",
        "FileVersion=2.2",
        "0,ReferenceTime=2000-01-01T12:00:00Z",
    ]
    f = read_acmi(path)
    assert (f.file_type, f.version) == ("text/acmi/tacview", "2.2")
    members = {oid: o for oid, o in f.objects.items() if o.get("Type") == "Air+FixedWing"}
    assert sorted(o["Name"] for o in members.values()) == ["lead", "wing"]
    log = pd.DataFrame(rows)
    for oid, obj in members.items():
        mine = log[log.member == obj["Name"]]
        s = np.array(f.samples[oid], dtype=float)
        assert np.allclose(s[:, 0], mine.t_s, atol=1e-9)  # a frame at every logged time
        _, lon, lat, alt, roll, pitch, yaw = s.T
        if earth == "flat":  # horizontal from the ellipsoid at the flown height; the altitude as flown
            ned = to_ned(lat, lon, h0 - mine.z_m.to_numpy(), lat0, lon0, h0)
            assert np.abs(alt - (h0 - mine.z_m.to_numpy())).max() < 0.01
            ned = ned[:, :2]
            want = mine[["x_m", "y_m"]].to_numpy()
        else:
            ned = to_ned(lat, lon, alt, lat0, lon0, h0)
            want = mine[["x_m", "y_m", "z_m"]].to_numpy()
        assert np.abs(ned - want).max() < 0.5
        assert np.abs(np.radians(roll) - mine.phi_rad).max() < 0.01
        assert np.abs(np.radians(pitch) - mine.theta_rad).max() < 0.01
        # yaw clockwise from north within [0, 360): the same direction as psi
        d_yaw = np.angle(np.exp(1j * (np.radians(yaw) - mine.psi_rad.to_numpy())))
        assert np.abs(d_yaw).max() < 0.01 and yaw.min() >= 0.0 and yaw.max() < 360.0
    statics = [o for o in f.objects.values() if "Static" in o.get("Type", "")]
    assert sorted(o["Type"] for o in statics) == ["Ground+Static+Building"] + ["Navaid+Static+Waypoint"] * 2
    obstacle = next(o for o in statics if o["Type"].startswith("Ground"))
    assert float(obstacle["Radius"]) == 40.0
    assert f.globals["Comments"] == "two members\\, one obstacle".replace("\\", "")


def test_zipped_acmi_holds_the_same_text(tmp_path):
    run_folder(tmp_path, flight_rows(5))
    text = export_run(tmp_path, "acmi").read_text()
    zipped = export_run(tmp_path, "acmi-zip")
    assert zipped.name == "replay.zip.acmi"
    with zipfile.ZipFile(zipped) as z:
        assert [z.read(n).decode() for n in z.namelist()] == [text]
    assert read_acmi(zipped).samples == read_acmi(text).samples


def test_a_run_exports_the_same_bytes_twice(tmp_path):
    run_folder(tmp_path, flight_rows(5))
    a = export_run(tmp_path, "acmi-zip").read_bytes()
    b = export_run(tmp_path, "acmi-zip").read_bytes()
    assert a == b


SPEC_LIKE = """FileType=text/acmi/tacview
FileVersion=2.2
// a comment line
0,ReferenceTime=2011-06-02T05:00:00Z
0,Title=Two\\, or three
#47.13
3000102,T=41.6251307|41.5910417|2000.14,Name=C172
#48.5
3000102,T=|41.6|2010.0
a01,T=5.1|45.2|1200|10.5|-3|271.4|100|200|270,Type=Air+FixedWing
#49
a01,T=||||||||275
0,Event=Message|a01|first line\\
second line
-3000102
"""


def test_the_reader_follows_the_specification_s_kinds_of_lines():
    f = read_acmi(SPEC_LIKE)
    assert f.globals == {"ReferenceTime": "2011-06-02T05:00:00Z", "Title": "Two, or three"}
    c172 = f.samples[0x3000102]
    assert c172[0][:4] == (47.13, 41.6251307, 41.5910417, 2000.14)
    assert c172[1][:4] == (48.5, 41.6251307, 41.6, 2010.0)  # an empty field keeps the last value
    a01 = f.samples[0xA01]
    assert a01[0] == (
        48.5,
        5.1,
        45.2,
        1200.0,
        10.5,
        -3.0,
        271.4,
    )  # 9 fields: lon lat alt roll pitch yaw u v hdg
    assert a01[1] == (49.0, *a01[0][1:])  # only the heading changed, not the yaw
    assert f.removed == {0x3000102: 49.0}
    assert f.events == [(49.0, "Message|a01|first line\nsecond line")]
    with pytest.raises(ValueError, match="FileType"):
        read_acmi("hello\nworld\n")
    with pytest.raises(ValueError, match="3, 5, 6 or 9"):
        read_acmi("FileType=text/acmi/tacview\nFileVersion=2.2\n1,T=1|2\n")


# -- KML --------------------------------------------------------------------------------------------------
def test_kml_parses_with_fastkml_one_track_per_member_over_the_log_s_time_span(tmp_path):
    from fastkml import kml

    rows = flight_rows()
    run_folder(tmp_path, rows, lat0=-33.9, lon0=151.2)
    path = export_run(tmp_path, "kml", tmp_path / "flight.kml")
    doc = kml.KML.parse(str(path))
    text = path.read_text()
    assert "gx:Track" in text and doc is not None
    root = ET.parse(path).getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2", "gx": "http://www.google.com/kml/ext/2.2"}
    tracks = root.findall(".//k:Placemark/gx:Track", ns)
    assert len(tracks) == 2
    names = [p.find("k:name", ns).text for p in root.findall(".//k:Placemark", ns) if p.find("gx:Track", ns)]
    assert names == ["lead", "wing"]
    log = pd.DataFrame(rows)
    for name, tr in zip(names, tracks, strict=True):
        when = pd.to_datetime([w.text for w in tr.findall("k:when", ns)])
        span = (when - pd.Timestamp("2000-01-01T12:00:00Z")).total_seconds()
        mine = log[log.member == name]
        assert span.min() == pytest.approx(mine.t_s.min()) and span.max() == pytest.approx(mine.t_s.max())
        coords = np.array([c.text.split() for c in tr.findall("gx:coord", ns)], dtype=float)
        ned = to_ned(coords[:, 1], coords[:, 0], coords[:, 2], -33.9, 151.2, 1000.0)
        assert np.abs(ned[:, :2] - mine[["x_m", "y_m"]].to_numpy()).max() < 0.5
        assert np.abs(coords[:, 2] - (1000.0 - mine.z_m.to_numpy())).max() < 0.01
    # fastkml sees the same: two gx:Track placemarks, waypoints and the obstacle's circle
    placemarks = [f for folder in doc.features[0].features for f in folder.features]
    kinds = sorted(type(p.kml_geometry or p.geometry).__name__ for p in placemarks)
    assert kinds.count("Track") == 2 and kinds.count("Polygon") == 1 and kinds.count("Point") == 3


# -- refusals ---------------------------------------------------------------------------------------------
def test_bad_inputs_are_refused_with_clear_messages(tmp_path, capsys):
    assert main(["export", str(tmp_path / "nowhere"), "--format", "acmi"]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["export", str(tmp_path), "--format", "tacview"])
    assert exc.value.code == 2
    assert "invalid choice: 'tacview'" in capsys.readouterr().err
    (tmp_path / "log.csv").write_text("t_s,member,x_m\n0,lead,0\n")
    assert main(["export", str(tmp_path), "--format", "kml"]) == 2
    assert "has no mission.toml" in capsys.readouterr().err
    run_folder(tmp_path, [{"t_s": 0.0, "member": "lead", "x_m": 0.0, "y_m": 0.0, "z_m": -50.0}])
    assert main(["export", str(tmp_path), "--format", "kml"]) == 2
    assert "lacks the columns ['phi_rad', 'theta_rad', 'psi_rad']" in capsys.readouterr().err
    run_folder(tmp_path, flight_rows(3))
    for out, needle in ((tmp_path, "is a folder"), (tmp_path / "no" / "x.acmi", "does not exist"),
                        ("/dev/null/x.acmi", "does not exist")):  # fmt: skip
        assert main(["export", str(tmp_path), "--format", "acmi", "--out", str(out)]) == 2
        assert needle in capsys.readouterr().err
    assert main(["export", str(tmp_path), "--format", "acmi", "--start", "yesterday"]) == 2
    assert "ISO 8601" in capsys.readouterr().err
    assert main(["export", str(tmp_path), "--format", "acmi", "--start", "2024-05-01T09:30:00Z"]) == 0
    assert "0,ReferenceTime=2024-05-01T09:30:00Z" in (tmp_path / "replay.acmi").read_text()
    with pytest.raises(UserError, match="not a replay format"):
        export_run(tmp_path, "gpx")


def test_an_empty_log_is_refused(tmp_path):
    run_folder(tmp_path, [row(0.0, "lead", 0.0, 0.0, -50.0)])
    (tmp_path / "log.csv").write_text("t_s,member,x_m,y_m,z_m,phi_rad,theta_rad,psi_rad\n")
    with pytest.raises(UserError, match="holds no rows"):
        load_replay(tmp_path)


def test_write_acmi_text_is_what_acmi_text_gives(tmp_path):
    run_folder(tmp_path, flight_rows(3))
    rp = load_replay(tmp_path)
    assert write_acmi(rp, tmp_path / "x.acmi").read_text().count("Type=Air+FixedWing") == 2


@pytest.mark.parametrize(
    ("logging", "needle"),
    [
        ({"export": ["acmi", "acmi"]}, "lists a format twice"),
        ({"export": ["ACMI"]}, "logging.export[0] = 'ACMI' is not a replay format"),
        ({"export": "acmi"}, "logging.export"),
        ({"flightgear": "0"}, "within [1024, 65535]"),
        ({"flightgear": "70000"}, "within [1024, 65535]"),
        ({"flightgear": "five"}, "must be a whole number"),
        ({"flightgear": "bad host!:5500"}, "the host must be"),
        ({"flightgear_rate_hz": float("nan")}, "flightgear_rate_hz must be finite"),
        ({"flightgear_rate_hz": 0.0}, "flightgear_rate_hz must be within (0, 1000]"),
        ({"flightgear_rate_hz": -5.0}, "flightgear_rate_hz must be within (0, 1000]"),
        ({"flightgear_rate_hz": 1e9}, "flightgear_rate_hz must be within (0, 1000]"),
        ({"flightgear_rate_hz": "fast"}, "flightgear_rate_hz"),
        ({"exprot": ["acmi"]}, "exprot"),
        ({"flightgear": "5500"}, "sim.earth = 'wgs84'"),  # the flat planet shrinks FlightGear's view
        ({"flightgear": "65535"}, "need ports up to 65535"),
    ],
)
def test_replay_settings_are_refused_before_flying(logging, needle):
    from uav_jsbsim.errors import UserError as Err

    d = mission_dict(earth="wgs84" if logging.get("flightgear") == "65535" else "flat", **logging)
    with pytest.raises(Err) as exc:
        mission_from_dict(d)
    assert needle in str(exc.value)


def test_the_live_stream_is_refused_on_the_twin():
    d = mission_dict(earth="flat", flightgear="5500")
    d["sim"]["backend"] = "twin"
    with pytest.raises(UserError, match=r"needs sim\.backend = 'jsbsim'"):
        mission_from_dict(d)


def test_an_independent_acmi_parser_reads_every_frame_as_the_log(tmp_path):
    """pyacmi (a third-party ACMI 2.x parser) reads the zipped file; every frame matches the log."""
    import pyacmi

    lat0, lon0, h0 = -12.5, 131.0, 200.0
    rows = flight_rows()
    run_folder(tmp_path, rows, earth="wgs84", lat0=lat0, lon0=lon0, h_ref=h0)
    acmi = pyacmi.Acmi()
    acmi.load_acmi(str(export_run(tmp_path, "acmi-zip")))
    assert (acmi.file_type, acmi.file_version) == ("text/acmi/tacview", 2.2)
    log = pd.DataFrame(rows)
    planes = [o for o in acmi.objects.values() if o.tags == "Air+FixedWing"]
    assert sorted(o.name for o in planes) == ["lead", "wing"]
    for obj in planes:
        mine = log[log.member == obj.name]
        series = {k: np.array(list(obj.data[k].values())) for k in ("Longitude", "Latitude", "Altitude",
                                                                   "Roll", "Pitch", "Yaw")}  # fmt: skip
        assert np.allclose(list(obj.data["Longitude"].keys()), mine.t_s)
        ned = to_ned(series["Latitude"], series["Longitude"], series["Altitude"], lat0, lon0, h0)
        assert np.abs(ned - mine[["x_m", "y_m", "z_m"]].to_numpy()).max() < 0.5
        for key, col in (("Roll", "phi_rad"), ("Pitch", "theta_rad"), ("Yaw", "psi_rad")):
            err = np.angle(np.exp(1j * (np.radians(series[key]) - mine[col].to_numpy())))
            assert np.abs(err).max() < 0.01, key
