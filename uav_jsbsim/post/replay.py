"""A finished (or interrupted) run folder read back for replay: tracks on the globe, geometry, names.

:func:`load_replay` reads ``RUN_DIR/log.csv`` and ``RUN_DIR/mission.toml`` and
places every logged row on the WGS84 ellipsoid through the mission origin
(``sim.lat0_deg``, ``sim.lon0_deg``, ``sim.h_ref_m``):

* ``sim.earth = "wgs84"``: exactly as JSBSim flew it (the mission frame's NED
  -> ECEF -> geodetic conversion of :mod:`uav_jsbsim.geodesy`, the one the
  backend sets its initial conditions with); the altitude is the height above
  the ellipsoid.
* ``sim.earth = "flat"``: the flat mission frame is laid on the ellipsoid's
  tangent plane at the origin (north and east distances kept to ~1e-5 m over
  10 km), and the altitude is the flown one, ``h_ref_m - z``.

Angles: the log's Euler angles (rad, NED: roll right wing down positive, pitch
nose up positive, yaw clockwise from north) are what Tacview and KML want, in
degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_jsbsim.errors import UserError
from uav_jsbsim.geodesy import WGS84_A_M, WGS84_B_M, Ellipsoid, MissionFrame, ecef_to_geodetic
from uav_jsbsim.mission import Mission

__all__ = ["REQUIRED_COLUMNS", "Replay", "Track", "load_replay", "place"]

#: Log columns a replay needs (time, member, NED position in m, Euler angles in rad).
REQUIRED_COLUMNS = ("t_s", "member", "x_m", "y_m", "z_m", "phi_rad", "theta_rad", "psi_rad")
WGS84 = Ellipsoid(WGS84_A_M, WGS84_B_M)


@dataclass(frozen=True)
class Track:
    """One member's logged flight on the globe (arrays of one length, in the log's order of time)."""

    name: str
    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    #: above the ellipsoid (wgs84 earth) or above MSL as flown (flat earth), m
    alt_m: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    #: heading, clockwise from true north, within [0, 360) deg
    yaw_deg: np.ndarray
    #: the logged mission-frame positions (K, 3), NED, m
    ned_m: np.ndarray


@dataclass(frozen=True)
class Point:
    """A waypoint or an obstacle on the globe."""

    label: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    #: an obstacle's safety radius, m (0 for a waypoint)
    radius_m: float = 0.0


@dataclass(frozen=True)
class Replay:
    """What the replay files show: the mission, the tracks, the waypoints and obstacles."""

    mission: Mission
    tracks: tuple[Track, ...]
    waypoints: tuple[tuple[Point, ...], ...]
    obstacles: tuple[Point, ...]


def place(mission: Mission, ned_m: np.ndarray) -> np.ndarray:
    """Mission-frame NED points (K, 3), m -> (K, 3) ``[lat_deg, lon_deg, alt_m]`` (see the module doc)."""
    sim = mission.sim
    frame = MissionFrame(math.radians(sim.lat0_deg), math.radians(sim.lon0_deg), sim.h_ref_m, WGS84)
    ned = np.asarray(ned_m, dtype=float).reshape(-1, 3)
    out = np.empty_like(ned)
    flat = sim.earth == "flat"
    for k, p in enumerate(ned):
        on_plane = (p[0], p[1], 0.0) if flat else p
        lat, lon, h = ecef_to_geodetic(frame.ecef_from_ned(np.asarray(on_plane)), WGS84)
        out[k] = math.degrees(lat), _lon_deg(lon), sim.h_ref_m - p[2] if flat else h
    return out


def _lon_deg(lon_rad: float) -> float:
    """Longitude within [-180, 180) deg (sim.lon0_deg may be given within [0, 360])."""
    return (math.degrees(lon_rad) + 180.0) % 360.0 - 180.0


def _read(run_dir: Path):
    from uav_jsbsim.mission import load_mission
    from uav_jsbsim.sim.logger import read_log

    if not run_dir.is_dir():
        raise UserError(f"run folder {run_dir} does not exist (give the --out folder of uav-jsbsim run)")
    for name in ("log.csv", "mission.toml"):
        if not (run_dir / name).is_file():
            raise UserError(f"{run_dir} has no {name}: not a run folder (uav-jsbsim run writes both)")
    log, _ = read_log(run_dir / "log.csv")
    missing = [c for c in REQUIRED_COLUMNS if c not in log.columns]
    if missing:
        raise UserError(f"{run_dir / 'log.csv'} lacks the columns {missing} a replay needs")
    if not len(log):
        raise UserError(f"{run_dir / 'log.csv'} holds no rows: nothing to replay")
    return load_mission(run_dir / "mission.toml"), log


def load_replay(run_dir: str | Path, mission: Mission | None = None) -> Replay:
    """Read a run folder into a :class:`Replay`; :class:`UserError` names what is missing.

    ``mission``: the mission as flown, when the caller has it (else read from ``mission.toml``).
    """
    run = Path(run_dir)
    flown, log = _read(run)
    mission = mission or flown
    tracks = []
    for name, rows in log.groupby("member", sort=False):
        rows = rows.sort_values("t_s", kind="stable")
        finite = np.isfinite(rows[["x_m", "y_m", "z_m"]].to_numpy(float)).all(axis=1)
        rows = rows[finite]  # a diverged run's last row: not a place
        ned = rows[["x_m", "y_m", "z_m"]].to_numpy(float)
        geo = place(mission, ned)
        tracks.append(
            Track(
                name=str(name),
                t_s=rows["t_s"].to_numpy(float),
                lat_deg=geo[:, 0],
                lon_deg=geo[:, 1],
                alt_m=geo[:, 2],
                roll_deg=np.degrees(rows["phi_rad"].to_numpy(float)),
                pitch_deg=np.degrees(rows["theta_rad"].to_numpy(float)),
                yaw_deg=np.degrees(rows["psi_rad"].to_numpy(float)) % 360.0,
                ned_m=ned,
            )
        )
    names = mission.member_names()
    waypoints = []
    for name, member in zip(names, mission.members, strict=True):
        wps = place(mission, np.asarray(member.waypoints_m, dtype=float)) if member.waypoints_m else []
        waypoints.append(tuple(Point(f"{name} WP{j + 1}", *map(float, g)) for j, g in enumerate(wps)))
    obstacles = tuple(
        Point(
            f"obstacle {j + 1}", *map(float, place(mission, np.asarray(o.position_m))[0]), o.safety_radius_m
        )
        for j, o in enumerate(mission.obstacles)
    )
    return Replay(mission, tuple(tracks), tuple(waypoints), obstacles)
