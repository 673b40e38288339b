"""The air of a mission sampled at given points, without flying anything (``uav-jsbsim air``).

Input rows ``t_s, member, x_m, y_m, z_m`` (the mission frame, NED, z = -50 is 50 m above the
origin); output the same rows with ``wind_n_m_s, wind_e_m_s, wind_d_m_s``: the wind over the
ground (steady + shear + the one-minus-cosine gusts + turbulence) the mission's members would
feel there and then.

* In the shared field (``wind.turbulence.field = "shared"``) the turbulence is the frozen
  field at the point (:class:`~uav_jsbsim.model.turbulence_field.TurbulenceField`): it depends
  on the time and the position only, so any points may be asked in any order; ``member`` does
  not matter. The field's scale lengths and advection are fixed, as in flight, by the mission's
  initial positions.
* In the independent series the turbulence is each member's own Dryden series (the twin's
  generator, :class:`~uav_jsbsim.model.environment.DrydenTurbulence`, seeded as in flight),
  flown through the member's points in time order at its mission airspeed: a member's rows must
  then have increasing times. (JSBSim's own generator, which flies this setting on JSBSim, draws
  other random numbers.)

The rotational terms (p, q, r) depend on the aircraft's attitude and airspeed history, which
points do not give: they are not sampled here.
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.errors import UserError
from uav_jsbsim.mission import Mission
from uav_jsbsim.model.environment import AirConfig, DrydenTurbulence, WindField, air_config
from uav_jsbsim.model.params import load_params

__all__ = ["INPUT_COLUMNS", "OUTPUT_COLUMNS", "sample_air"]

INPUT_COLUMNS = ("t_s", "member", "x_m", "y_m", "z_m")
OUTPUT_COLUMNS = (*INPUT_COLUMNS, "wind_n_m_s", "wind_e_m_s", "wind_d_m_s")


def _check_points(points: np.ndarray, n_members: int) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != len(INPUT_COLUMNS):
        raise UserError(f"points need the columns {', '.join(INPUT_COLUMNS)}; got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise UserError("points hold a value that is not a finite number (NaN or inf)")
    if (pts[:, 0] < 0.0).any():
        raise UserError("t_s must be >= 0 s (the air starts at the start of the run)")
    m = pts[:, 1]
    if (m != np.round(m)).any() or (m < 0).any() or (m >= n_members).any():
        raise UserError(f"member must be a whole number within [0, {n_members - 1}] (the mission's members)")
    return pts


def sample_air(mission: Mission, points: np.ndarray) -> np.ndarray:
    """(K, 3) the wind (NED, m/s) of ``mission`` at the points (K, 5) ``t_s, member, x, y, z``."""
    n = mission.n_members
    pts = _check_points(points, n)
    air = air_config(mission.wind, mission.seed, n, mission.sim.ground_altitude_m)
    b_m = float(np.max(load_params(mission.aircraft.name).b_m))
    field = WindField(air, wingspan_m=b_m, h_ref_m=mission.sim.h_ref_m)
    x0 = np.zeros((n, 12))
    x0[:, 0:3] = [m.initial_position_m for m in mission.members]
    x0[:, 3] = [m.airspeed_m_s for m in mission.members]
    out = np.zeros((pts.shape[0], 3))
    for t in np.unique(pts[:, 0]):  # the mean wind (and the shared field) at each time
        rows = np.flatnonzero(pts[:, 0] == t)
        x = np.zeros((rows.size, 12))
        x[:, 0:3] = pts[rows, 2:5]  # the points' positions, as states
        out[rows] = field.mean_wind_ned(float(t), x)
        if field.shared is not None:
            if field.shared.qr.shape[1] != n:
                field.reset(x0)
            out[rows] += field.shared.gusts_ned(float(t), x)
    if air.wind.turbulence.enabled and field.shared is None:
        _independent_series(air, b_m, mission, pts, out)
    return out


def _independent_series(
    air: AirConfig, b_m: float, mission: Mission, pts: np.ndarray, out: np.ndarray
) -> None:
    """Each member's own Dryden series along its points (in time order, at its airspeed) into ``out``."""
    tb = air.wind.turbulence
    psi = air.wind.mean_heading_rad
    c, s = math.cos(psi), math.sin(psi)
    for i in range(air.n_members):
        rows = np.flatnonzero(pts[:, 1] == i)
        if rows.size == 0:
            continue
        t = pts[rows, 0]
        if (np.diff(t) <= 0.0).any():
            raise UserError(
                f"member {i}'s points must have increasing t_s (its own series is flown in order)"
            )
        gen = DrydenTurbulence(tb.exceedance_index, tb.w20_m_s, b_m, [air.member_seeds[i]])
        v = np.array([mission.members[i].airspeed_m_s])
        alt = mission.sim.h_ref_m - pts[rows, 4]
        uvw = np.empty((rows.size, 3))
        uvw[0] = gen.reset(v, alt[:1], mission.sim.dt_s)[0][0]
        for k in range(1, rows.size):
            uvw[k] = gen.step(t[k] - t[k - 1], v, alt[k : k + 1])[0][0]
        out[rows, 0] += c * uvw[:, 0] - s * uvw[:, 1]  # turbulence axes (x along the mean wind) -> NED
        out[rows, 1] += s * uvw[:, 0] + c * uvw[:, 1]
        out[rows, 2] += uvw[:, 2]
