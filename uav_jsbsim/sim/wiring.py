"""Build a mission's controller: onboard model, kind, gains and MPC settings."""

from __future__ import annotations

from uav_jsbsim.config import ConfigError
from uav_jsbsim.control import make_controller
from uav_jsbsim.control.base import Controller
from uav_jsbsim.mission import Mission
from uav_jsbsim.model.params import load_params
from uav_jsbsim.model.twin import Environment

MPC_KINDS = ("di_mpc", "attitude_di_mpc")


def controller_for_mission(mission: Mission, trims: list | None = None) -> tuple[Controller, int]:
    """The mission's controller and the preview length H it needs (0 without MPC).

    The onboard (DI) model is the aircraft file's nominal model with
    ``aircraft.onboard_overrides`` applied: it does not see
    ``aircraft.truth_overrides``, which perturb the flown model only.
    """
    ctrl = mission.controller
    try:
        params = load_params(mission.aircraft.name).replace(**mission.aircraft.onboard_overrides)
    except Exception as exc:
        raise ConfigError(f"aircraft.onboard_overrides: {exc}") from exc
    env = Environment(h_ref_m=mission.sim.h_ref_m, temperature_offset_K=mission.sim.temperature_offset_K)
    gains = dict(ctrl.gains)
    if ctrl.kind not in ("classical", "classical_rate"):
        # Both backends act on a command one step late (JSBSim integrates before
        # it reads inputs); DI and MPC predict the state one step ahead for it.
        gains.setdefault("input_delay_s", mission.sim.dt_s)
    horizon = 0
    if ctrl.kind in MPC_KINDS:
        for k, v in mission.mpc.controller_kwargs().items():
            gains.setdefault(k, v)
        # The MPC shifts its reference by the latency: it needs that many more preview columns.
        horizon = mission.mpc.horizon + round(gains["input_delay_s"] / mission.mpc.ts_s)
    try:
        controller = make_controller(
            ctrl.kind, params=params, env=env, dt_s=mission.sim.dt_s * ctrl.every,
            n_members=mission.n_members, **gains,
        )  # fmt: skip
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"controller: {exc} (check [controller.gains] and [mpc])") from exc
    return controller, horizon
