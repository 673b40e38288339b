"""Controllers of the paper (dynamic inversion + MPC) and the classical baseline.

All controllers follow :class:`~uav_jsbsim.control.base.Controller`
(``reset(x0, u_trim)``, ``step(t, x, ref) -> (command, StepInfo)``) and are
vectorised over members. The kinds, the references each can follow and how
each is built are one table, :data:`uav_jsbsim.control.registry.CONTROLLERS`;
:func:`make_controller` builds one by name. All kinds hold the airspeed
reference with the same PI throttle loop
(:class:`~uav_jsbsim.control.airspeed.AirspeedPI`).
"""

from __future__ import annotations

from typing import Any

from uav_jsbsim.control.airspeed import AirspeedPI
from uav_jsbsim.control.base import (
    STATUS_CLOSED_FORM,
    STATUS_FALLBACK,
    STATUS_NONE,
    STATUS_SOLVED,
    Controller,
    Reference,
    StepInfo,
)
from uav_jsbsim.control.di import AttitudeDI, RateDI
from uav_jsbsim.control.mpc import IntegratorMPC, MPCSettings, MPCSolution, RateMPC, RateMPCGains
from uav_jsbsim.control.onboard import OnboardModel
from uav_jsbsim.control.pid import ClassicalAttitude, ClassicalAttitudeGains, ClassicalRate
from uav_jsbsim.control.registry import CONTROLLERS, MPC_SETTINGS, build_controller, controller_kind
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment

__all__ = [
    "CONTROLLERS",
    "STATUS_CLOSED_FORM",
    "STATUS_FALLBACK",
    "STATUS_NONE",
    "STATUS_SOLVED",
    "AirspeedPI",
    "AttitudeDI",
    "ClassicalAttitude",
    "ClassicalAttitudeGains",
    "ClassicalRate",
    "Controller",
    "IntegratorMPC",
    "MPCSettings",
    "MPCSolution",
    "OnboardModel",
    "RateDI",
    "RateMPC",
    "RateMPCGains",
    "Reference",
    "StepInfo",
    "build_controller",
    "controller_kind",
    "make_controller",
]


def make_controller(
    kind: str,
    *,
    params: AircraftParams,
    env: Environment | None = None,
    dt_s: float,
    n_members: int,
    **settings: Any,
) -> Controller:
    """Build a controller by kind name (see :data:`~uav_jsbsim.control.registry.CONTROLLERS`).

    ``settings`` are gains (``k_rate_1_s``, ``kp_phi``, ...), MPC settings
    (``horizon``, ``ts_s``, ``w_rate``, ``solver``, ... for the kinds that use
    the MPC), ``input_delay_s`` (the latency the DI kinds compensate) and ``outputs``
    (a :class:`~uav_jsbsim.backends.base.PlantOutputs`, for the INDI kinds).

    Raises
    ------
    ValueError
        For an unknown kind, a setting the kind does not take, or an impossible value.
    """
    entry = controller_kind(kind, where="kind")
    delay = settings.pop("input_delay_s", 0.0)
    outputs = settings.pop("outputs", None)
    if outputs is not None and not entry.needs_outputs:
        raise ValueError(f"controller '{kind}' reads no backend outputs (outputs)")
    mpc = {k: settings.pop(k) for k in list(settings) if k in MPC_SETTINGS}
    if mpc and not entry.uses_mpc:
        raise ValueError(f"controller '{kind}' has no MPC; settings {sorted(mpc)} do not apply")
    if delay and not entry.compensates_latency:
        raise ValueError(f"controller '{kind}' does not compensate input latency (input_delay_s)")
    if entry.uses_mpc:
        mpc.setdefault("ts_s", dt_s)
    return build_controller(
        kind,
        params=params,
        env=env,
        n_members=n_members,
        dt_s=dt_s,
        input_delay_s=delay,
        mpc=mpc,
        gains=settings,
        outputs=outputs,
    )
