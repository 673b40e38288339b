"""Sensors and state estimation: the controllers and the guidance fly on what an autopilot measures.

``[sensors]`` (:class:`~uav_jsbsim.sensing.settings.SensorsSection`) and ``[estimation]``
(:class:`~uav_jsbsim.sensing.settings.EstimationSection`) of a mission choose between the truth
(default: the null object :class:`~uav_jsbsim.sensing.estimator.TruthSensing`) and Beard &
McLain's sensor models with an error-state INS/GPS EKF per member. See ``docs/sensing.md``.
"""

from __future__ import annotations

from uav_jsbsim.sensing.settings import EstimationSection, SensorsSection
from uav_jsbsim.validate import require

__all__ = ["EstimationSection", "SensorsSection", "build_sensing", "check_sensing", "member_sensors"]


def member_sensors(mission) -> tuple[SensorsSection, ...]:
    """Each member's ``[sensors]``: its own ``members[i].sensors`` if it has one, else the mission's."""
    return tuple(m.sensors if m.sensors is not None else mission.sensors for m in mission.members)


def _check_one(sensors: SensorsSection, where: str, dt_s: float, duration_s: float) -> None:
    from uav_jsbsim.sensing.sensors import ticks_per_sample

    for name in ("imu", "gps", "air_data", "mag"):
        ticks_per_sample(getattr(sensors, name).rate_hz, dt_s, f"{where}.{name}.rate_hz")
    lat = sensors.gps.latency_s / dt_s
    require(
        abs(lat - round(lat)) < 1e-6 * max(1.0, lat),
        f"{where}.gps.latency_s = {sensors.gps.latency_s:g} s must be a whole number of "
        f"sim.dt_s = {dt_s:g} s",
    )
    for i, (t0, _) in enumerate(sensors.gps.outages_s):
        require(
            t0 < duration_s,
            f"{where}.gps.outages_s[{i}] starts at {t0:g} s, after the flight ends "
            f"(sim.duration_s = {duration_s:g} s)",
        )


def check_sensing(mission) -> None:
    """Mission-level checks (ValueError naming the field): the two sections together, the clock,
    and every member's own ``sensors`` table."""
    sensors, estimation, sim = mission.sensors, mission.estimation, mission.sim
    require(
        not estimation.on or sensors.on,
        "estimation.kind = 'ekf' needs measurements: set sensors.model = 'beard_mclain'",
    )
    names = mission.member_names()
    for i, own in enumerate(m.sensors for m in mission.members):
        require(
            own is None or own.model == sensors.model,
            f"members[{i}].sensors.model = {own.model if own else ''!r} ({names[i]}) differs from the "
            f"mission's sensors.model = {sensors.model!r}: every member measures or none does; a "
            "member's sensors table changes its sensors' parameters",
        )
    if not sensors.on:
        return
    _check_one(sensors, "sensors", sim.dt_s, sim.duration_s)
    for i, m in enumerate(mission.members):
        if m.sensors is not None:
            _check_one(m.sensors, f"members[{i}].sensors", sim.dt_s, sim.duration_s)


def build_sensing(mission, backend):
    """The mission's sensing between ``backend`` and the laws: the truth, or sensors (+ EKF)."""
    from uav_jsbsim.sensing.estimator import EstimatedSensing, TruthSensing

    if not mission.sensors.on:
        return TruthSensing()
    from uav_jsbsim.model.atmosphere import StandardAtmosphere
    from uav_jsbsim.model.twin import Environment
    from uav_jsbsim.sensing.sensors import SensorTiming

    sim = mission.sim
    rho0 = float(StandardAtmosphere(sim.temperature_offset_K).temperature_pressure_density(sim.h_ref_m)[2])
    g = float(Environment(h_ref_m=sim.h_ref_m).gravity_m_s2(sim.h_ref_m))
    timing = SensorTiming(sim.dt_s, rho0, sim.duration_s)
    return EstimatedSensing(backend, member_sensors(mission), mission.estimation, timing, mission.seed, g)
