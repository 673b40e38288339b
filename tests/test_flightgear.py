"""The live FlightGear stream: JSBSim's FLIGHTGEAR output, FGNetFDM version 24 over UDP, one port per member.

Packets are decoded after FlightGear's ``src/Network/net_fdm.hxx`` (version 24, network byte
order: uint32 version, uint32 padding, then longitude, latitude (rad) and altitude (m) as
doubles, agl, phi, theta, psi (rad) as floats, ...; 408 bytes) and compared with the run's log
through the closed-form WGS84 geodetic -> ECEF conversion of tests/test_export.py.
"""

import math
import socket
import struct

import numpy as np
import pandas as pd
import pytest

from tests.test_export import to_ned
from uav_jsbsim.cli import main
from uav_jsbsim.mission import load_mission
from uav_jsbsim.sim.runner import run_mission

# One worker flies these tests one after the other (pytest -n 2 --dist loadgroup): one of them streams
# to ports it has just freed, which a listener of another test, bound at the same time, could be given.
pytestmark = pytest.mark.xdist_group("flightgear-udp")

FGNETFDM_SIZE, FGNETFDM_VERSION = 408, 24
LAT0, LON0 = 46.5, 7.5


def listeners(n: int) -> tuple[int, list[socket.socket]]:
    """``n`` UDP sockets on localhost on consecutive free ports; returns the first port and them."""
    for _ in range(50):
        first = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        first.bind(("127.0.0.1", 0))
        port, socks = first.getsockname()[1], [first]
        try:
            for i in range(1, n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port + i))
        except OSError:
            for s in socks:
                s.close()
            continue
        if port + n - 1 <= 65535 and port >= 1024:
            for s in socks:
                s.settimeout(0.0)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            return port, socks
    raise RuntimeError("no consecutive free UDP ports")  # pragma: no cover


def drain(sock: socket.socket) -> list[bytes]:
    out = []
    while True:
        try:
            out.append(sock.recv(4096))
        except BlockingIOError:
            return out


def mission(port: int | None, rate_hz: float = 50.0):
    over = ["sim.earth=wgs84", f"sim.lat0_deg={LAT0}", f"sim.lon0_deg={LON0}", "sim.duration_s=1",
            "logging.plots=false", "logging.solve_time=false", "logging.every_n_steps=1"]  # fmt: skip
    if port is not None:
        over += [f'logging.flightgear="127.0.0.1:{port}"', f"logging.flightgear_rate_hz={rate_hz}"]
    return load_mission("formation_obstacle.toml", over)


@pytest.mark.slow
def test_each_member_streams_native_fdm_packets_that_match_the_log_within_a_metre(tmp_path):
    port, socks = listeners(2)
    try:
        m = mission(port)
        run_mission(m, tmp_path / "run")
        packets = [drain(s) for s in socks]
    finally:
        for s in socks:
            s.close()
    log = pd.read_csv(tmp_path / "run" / "log.csv")
    for name, got in zip(m.member_names(), packets, strict=True):
        assert len(got) >= 40, f"{name}: {len(got)} packets in 1 s at 50 Hz"
        assert {len(p) for p in got} == {FGNETFDM_SIZE}
        assert {struct.unpack("!I", p[:4])[0] for p in got} == {FGNETFDM_VERSION}
        lon, lat, alt = np.array([struct.unpack("!ddd", p[8:32]) for p in got]).T
        phi = np.array([struct.unpack("!f", p[36:40])[0] for p in got])
        ned = to_ned(np.degrees(lat), np.degrees(lon), alt, LAT0, LON0, m.sim.h_ref_m)
        mine = log[log.member == name][["x_m", "y_m", "z_m"]].to_numpy()
        # every packet is a logged state of this member (the log has every 5 ms step)
        dist = np.linalg.norm(ned[:, None, :] - mine[None, :, :], axis=2).min(axis=1)
        assert dist.max() < 1.0, f"{name}: a packet {dist.max():.2f} m from the logged track"
        assert np.abs(phi).max() < math.radians(60)
    # the two members' packets are the two members (50 m apart at the start), not one member twice
    assert np.linalg.norm(ned[0] - log[log.member == m.member_names()[0]][["x_m", "y_m", "z_m"]].iloc[0]) > 20


@pytest.mark.slow
def test_a_stream_nobody_listens_to_changes_nothing(tmp_path):
    port, socks = listeners(2)
    for s in socks:
        s.close()  # nobody listens on these ports now
    run_mission(mission(None), tmp_path / "plain")
    run_mission(mission(port), tmp_path / "streamed")
    assert (tmp_path / "plain" / "log.csv").read_bytes() == (tmp_path / "streamed" / "log.csv").read_bytes()


@pytest.mark.parametrize(
    ("value", "needle"),
    [("0", "within [1024, 65535]"), ("host:", "must be a whole number"), ("99999", "within [1024, 65535]"),
     ("x y:5500", "the host must be")],
)  # fmt: skip
def test_a_bad_flightgear_port_is_refused_before_flying(tmp_path, capsys, value, needle):
    code = main(["run", "formation_obstacle.toml", "--out", str(tmp_path / "o"), "--flightgear", value,
                 "--set", "sim.earth=wgs84"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert needle in err and "--flightgear" in err
    assert not (tmp_path / "o" / "log.csv").exists()


def test_the_flat_earth_stream_is_refused_with_the_fix(tmp_path, capsys):
    assert main(["run", "formation_obstacle.toml", "--out", str(tmp_path / "o"), "--flightgear", "5500"]) == 2
    assert "--set sim.earth=wgs84" in capsys.readouterr().err
    assert main(["run", "formation_obstacle.toml", "--out", str(tmp_path / "p"), "--flightgear", "5500",
                 "--set", "sim.earth=wgs84", "--flightgear-rate", "0"]) == 2  # fmt: skip
    assert "logging.flightgear_rate_hz must be within (0, 1000]" in capsys.readouterr().err
