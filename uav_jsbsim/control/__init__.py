"""Controllers of the paper (dynamic inversion + MPC) and the classical baseline.

All controllers follow :class:`~uav_jsbsim.control.base.Controller`
(``reset(x0, u_trim)``, ``step(t, x, ref) -> (command, StepInfo)``) and are
vectorised over members. Build them by name with :func:`make_controller`:

===================  ==========================================  =================================
kind                 what                                        Reference fields it reads
===================  ==========================================  =================================
``di_mpc``           rate tracking: DI + MPC with preview        ``rates_rad_s`` (N, H + 1, 3)
``di``               rate tracking: DI + proportional rate loop  ``rates_rad_s`` (column 0)
``attitude_di``      outer PI DI (phi, theta, beta) + DI + P     ``attitude_rad`` (N, 3)
``attitude_di_mpc``  outer PI DI (phi, theta, beta) + DI + MPC   ``attitude_rad`` (N, 3)
``classical``        PID roll/pitch, PI sideslip (B&M ch. 6)     ``attitude_rad`` (N, 3)
``classical_rate``   PI rate loops on the surfaces               ``rates_rad_s`` (column 0)
===================  ==========================================  =================================

All kinds also read ``airspeed_m_s`` (N,) and hold it with the same PI
throttle loop (:class:`~uav_jsbsim.control.airspeed.AirspeedPI`).
"""

from __future__ import annotations

import inspect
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
from uav_jsbsim.control.di import AttitudeDI, RateDI, dynamic_inversion
from uav_jsbsim.control.mpc import IntegratorMPC, MPCSolution, RateMPC
from uav_jsbsim.control.onboard import OnboardModel
from uav_jsbsim.control.pid import ClassicalAttitude, ClassicalRate
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment

__all__ = [
    "CONTROLLER_KINDS",
    "REFERENCE_FIELDS",
    "STATUS_CLOSED_FORM",
    "STATUS_FALLBACK",
    "STATUS_NONE",
    "STATUS_SOLVED",
    "AirspeedPI",
    "AttitudeDI",
    "ClassicalAttitude",
    "ClassicalRate",
    "Controller",
    "IntegratorMPC",
    "MPCSolution",
    "OnboardModel",
    "RateDI",
    "RateMPC",
    "Reference",
    "StepInfo",
    "dynamic_inversion",
    "make_controller",
]

#: Controller kinds understood by :func:`make_controller`.
CONTROLLER_KINDS: tuple[str, ...] = (
    "di_mpc",
    "di",
    "attitude_di",
    "attitude_di_mpc",
    "classical",
    "classical_rate",
)

#: The :class:`Reference` fields each kind reads (besides ``airspeed_m_s``, which all read).
REFERENCE_FIELDS: dict[str, tuple[str, ...]] = {
    "di_mpc": ("airspeed_m_s", "rates_rad_s"),
    "di": ("airspeed_m_s", "rates_rad_s"),
    "attitude_di": ("airspeed_m_s", "attitude_rad"),
    "attitude_di_mpc": ("airspeed_m_s", "attitude_rad"),
    "classical": ("airspeed_m_s", "attitude_rad"),
    "classical_rate": ("airspeed_m_s", "rates_rad_s"),
}

_FIXED = {"params", "env", "n_members", "dt_s"}


def _keywords(cls: type) -> set[str]:
    return set(inspect.signature(cls.__init__).parameters) - {"self"} - _FIXED


def make_controller(
    kind: str,
    *,
    params: AircraftParams,
    env: Environment | None = None,
    dt_s: float,
    n_members: int,
    **gains: Any,
) -> Controller:
    """Build a controller by kind name (see the module docstring for the kinds).

    Parameters
    ----------
    kind : one of :data:`CONTROLLER_KINDS`
    params : onboard aircraft parameters (may differ from the truth model)
    env : onboard environment (default :class:`Environment()`); the classical
        controllers do not use it
    dt_s : control period (s); also the MPC step ``ts_s`` unless given
    n_members : number of members
    **gains : keyword arguments of the controller class, e.g. ``k_rate_1_s``,
        ``horizon``, ``w_rate``, ``w_input``, ``v_max_rad_s2``,
        ``rate_max_rad_s``, ``solver``, ``input_delay_s``, ``kp_phi``. For the
        attitude kinds, names the outer loop does not take go to its inner
        loop (RateDI or RateMPC).

    Raises
    ------
    ValueError
        For an unknown kind, an unknown gain name, or an impossible setting.
    """
    if kind not in CONTROLLER_KINDS:
        raise ValueError(f"unknown controller kind '{kind}'; use one of {list(CONTROLLER_KINDS)}")
    common: dict[str, Any] = {"params": params, "n_members": n_members, "dt_s": dt_s}
    if kind in ("classical", "classical_rate"):
        cls = ClassicalAttitude if kind == "classical" else ClassicalRate
        _check_names(kind, gains, _keywords(cls))
        return cls(**common, **gains)
    common["env"] = env
    if kind == "di":
        _check_names(kind, gains, _keywords(RateDI))
        return RateDI(**common, **gains)
    if kind == "di_mpc":
        _check_names(kind, gains, _keywords(RateMPC))
        gains.setdefault("ts_s", dt_s)
        return RateMPC(**common, **gains)
    inner_cls = RateMPC if kind == "attitude_di_mpc" else RateDI
    outer_names = _keywords(AttitudeDI) - {"inner", "inner_options"}
    inner_names = _keywords(inner_cls)
    _check_names(kind, gains, outer_names | inner_names)
    outer = {k: v for k, v in gains.items() if k in outer_names}
    inner = {k: v for k, v in gains.items() if k not in outer_names}
    return AttitudeDI(
        **common, **outer, inner="mpc" if kind == "attitude_di_mpc" else "di", inner_options=inner
    )


def _check_names(kind: str, gains: dict[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(gains) - allowed)
    if unknown:
        raise ValueError(f"controller '{kind}' has no setting(s) {unknown}; it accepts {sorted(allowed)}")
