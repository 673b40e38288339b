"""Geodetic <-> ECEF <-> local NED conversions for the mission frame.

The mission frame is a local NED frame whose origin is a geodetic point
(latitude, longitude) at a reference altitude above mean sea level. Positions
are converted exactly through ECEF for an ellipsoid with semi-axes (a, b), so
the same code serves JSBSim's WGS84 earth and the huge sphere of the flat-earth
planet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WGS84_A_M = 6378137.0
WGS84_B_M = 6356752.314245


@dataclass(frozen=True)
class Ellipsoid:
    a_m: float
    b_m: float

    @property
    def e2(self) -> float:
        return 1.0 - (self.b_m / self.a_m) ** 2


def geodetic_to_ecef(lat_rad: float, lon_rad: float, h_m: float, ell: Ellipsoid) -> np.ndarray:
    """ECEF position (m) of a geodetic point."""
    sl, cl = math.sin(lat_rad), math.cos(lat_rad)
    n = ell.a_m / math.sqrt(1.0 - ell.e2 * sl * sl)
    return np.array(
        [
            (n + h_m) * cl * math.cos(lon_rad),
            (n + h_m) * cl * math.sin(lon_rad),
            (n * (1.0 - ell.e2) + h_m) * sl,
        ]
    )


def ecef_to_geodetic(xyz_m: np.ndarray, ell: Ellipsoid) -> tuple[float, float, float]:
    """Geodetic latitude, longitude (rad) and height (m) of an ECEF point (Bowring, iterated)."""
    x, y, z = (float(v) for v in xyz_m)
    lon = math.atan2(y, x)
    rho = math.hypot(x, y)
    e2 = ell.e2
    lat = math.atan2(z, rho * (1.0 - e2))
    for k in range(9):  # eight updates of the latitude, then the height at the last one
        sl = math.sin(lat)
        n = ell.a_m / math.sqrt(1.0 - e2 * sl * sl)
        h = rho / math.cos(lat) - n if abs(lat) < 1.4 else z / sl - n * (1.0 - e2)
        if k < 8:
            lat = math.atan2(z, rho * (1.0 - e2 * n / (n + h)))
    return lat, lon, h


def ecef_to_ned_matrix(lat_rad: float, lon_rad: float) -> np.ndarray:
    """Rotation ECEF -> local NED at a geodetic point."""
    sl, cl = math.sin(lat_rad), math.cos(lat_rad)
    so, co = math.sin(lon_rad), math.cos(lon_rad)
    return np.array(
        [
            [-sl * co, -sl * so, cl],
            [-so, co, 0.0],
            [-cl * co, -cl * so, -sl],
        ]
    )


class MissionFrame:
    """Local NED frame at a geodetic origin (lat, lon, reference altitude above MSL)."""

    def __init__(self, lat_rad: float, lon_rad: float, h_ref_m: float, ell: Ellipsoid) -> None:
        self.lat_rad, self.lon_rad, self.h_ref_m, self.ell = lat_rad, lon_rad, h_ref_m, ell
        self.origin_ecef_m = geodetic_to_ecef(lat_rad, lon_rad, h_ref_m, ell)
        self.R_ecef2ned = ecef_to_ned_matrix(lat_rad, lon_rad)

    def ned_from_ecef(self, ecef_m: np.ndarray) -> np.ndarray:
        return self.R_ecef2ned @ (np.asarray(ecef_m) - self.origin_ecef_m)

    def ecef_from_ned(self, ned_m: np.ndarray) -> np.ndarray:
        return self.origin_ecef_m + self.R_ecef2ned.T @ np.asarray(ned_m, dtype=float)

    def geodetic_from_ned(self, ned_m: np.ndarray) -> tuple[float, float, float]:
        return ecef_to_geodetic(self.ecef_from_ned(ned_m), self.ell)
