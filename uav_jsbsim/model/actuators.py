"""Surface actuators: the ``[aircraft.actuators]`` setting, on both backends.

``model = "ideal"`` (the default, the paper's): a surface is where it is commanded, within its
travel, from the next step on. ``model = "first_order"``: each surface is a servo with a
first-order lag of time constant ``time_constant_s`` and a rate limit ``rate_limit_deg_s``, one
value for all surfaces or one per surface ``[aileron, elevator, rudder]``.

The same model on both backends:

* JSBSim flies it in its flight-control system: the aircraft file is copied (in a temporary
  folder) with each surface's pass-through ``<pure_gain>`` replaced by an ``<actuator>`` with
  ``<lag>`` (``1 / tau``) and ``<rate_limit>`` (JSBSim's reference manual, "actuator"); the
  shipped file, and so every "ideal" mission, is untouched;
* the twin runs the same discrete law, operation for operation
  (:mod:`uav_jsbsim.model._jit_actuators`), before its step clips the command.

The surface positions both backends report (JSBSim ``fcs/*-pos-rad``) are the actuators'
outputs, which is what the INDI kinds take their increment on (Sieberling, Chu & Mulder 2010;
Smeur, Chu & de Croon 2016).

Typical values for the small electric servos of a 10-15 kg UAV: a no-load speed of 0.1-0.2 s
per 60 deg (300-600 deg/s), much less under the hinge moment in flight; a bandwidth of 3-8 Hz,
i.e. tau = 0.02-0.05 s. The defaults of ``first_order`` (tau = 0.05 s, 120 deg/s) sit at the
slow end of that range.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from uav_jsbsim.model._jit_actuators import ACT_CA, ACT_CB, ACT_STEP

__all__ = [
    "ACTUATOR_MODELS",
    "RATE_LIMIT_RANGE_DEG_S",
    "SURFACE_PROPERTIES",
    "TIME_CONSTANT_RANGE_S",
    "ActuatorSection",
    "rewrite_actuators",
]

ActuatorModel = Literal["ideal", "first_order"]
ACTUATOR_MODELS = ("ideal", "first_order")
#: the surfaces, in command order, by the JSBSim property each one's position is
SURFACE_PROPERTIES = ("fcs/aileron-pos-rad", "fcs/elevator-pos-rad", "fcs/rudder-pos-rad")
_SURFACES = ("aileron", "elevator", "rudder")
#: accepted time constants (s): above 1 s a surface is not a control any more
TIME_CONSTANT_RANGE_S = (0.0, 1.0)
#: accepted rate limits (deg/s): up to several times the fastest hobby servo
RATE_LIMIT_RANGE_DEG_S = (0.0, 5000.0)

Per = float | tuple[float, float, float]


def _per_surface(name: str, value: object, low: float, high: float, unit: str) -> tuple[float, float, float]:
    """``value`` as three floats [aileron, elevator, rudder] within ``(low, high]``, or a clear refusal."""
    where = f"aircraft.actuators.{name}"
    items = value if isinstance(value, tuple | list) else (value,) * 3
    if len(items) != 3:
        raise ValueError(f"{where} must be a number or 3 numbers [aileron, elevator, rudder], got {value!r}")
    # a number (not true/false) within the range; the range is finite, so inf and NaN are refused too
    if any(isinstance(v, bool) or not isinstance(v, int | float) or not low < v <= high for v in items):
        raise ValueError(
            f"{where} must be within ({low:g}, {high:g}] {unit} (one or 3 numbers), got {value!r}"
        )
    return tuple(float(v) for v in items)


@dataclass(frozen=True)
class ActuatorSection:
    """``[aircraft.actuators]``: how the control surfaces follow their commands.

    Parameters
    ----------
    model : ``"ideal"`` (default: the commanded position, within the travel) or ``"first_order"``
        (a lag and a rate limit per surface, flown by JSBSim's FCS and by the twin alike)
    time_constant_s : the lag's time constant tau (s), one for all or ``[aileron, elevator,
        rudder]``; within (0, 1] and at least the simulation step (used with ``first_order``)
    rate_limit_deg_s : the largest surface rate (deg/s), one or three; within (0, 5000]
    """

    model: ActuatorModel = "ideal"
    time_constant_s: Per = 0.05
    rate_limit_deg_s: Per = 120.0

    def __post_init__(self) -> None:
        if self.model not in ACTUATOR_MODELS:
            raise ValueError(
                f"aircraft.actuators.model must be one of {', '.join(map(repr, ACTUATOR_MODELS))}, "
                f"got {self.model!r}"
            )
        _per_surface("time_constant_s", self.time_constant_s, *TIME_CONSTANT_RANGE_S, "s")
        _per_surface("rate_limit_deg_s", self.rate_limit_deg_s, *RATE_LIMIT_RANGE_DEG_S, "deg/s")

    @property
    def ideal(self) -> bool:
        return self.model == "ideal"

    @property
    def tau_s(self) -> tuple[float, float, float]:
        return _per_surface("time_constant_s", self.time_constant_s, *TIME_CONSTANT_RANGE_S, "s")

    @property
    def rate_rad_s(self) -> tuple[float, float, float]:
        """The rate limits in rad/s, as written to JSBSim (round-trip precision)."""
        rates = _per_surface("rate_limit_deg_s", self.rate_limit_deg_s, *RATE_LIMIT_RANGE_DEG_S, "deg/s")
        return tuple(math.radians(v) for v in rates)

    def lag_1_s(self) -> tuple[float, float, float]:
        """JSBSim's ``<lag>`` value C1 = 1 / tau (1/s) per surface."""
        return tuple(1.0 / t for t in self.tau_s)

    def check_step(self, dt_s: float) -> None:
        """Refuse a time constant below the simulation step: Tustin's lag rings (cb < 0) there."""
        if not self.ideal and min(self.tau_s) < dt_s:
            raise ValueError(
                f"aircraft.actuators.time_constant_s = {self.time_constant_s!r} is below sim.dt_s = "
                f"{dt_s:g} s: a lag that fast cannot be flown at this step (its discrete form rings); "
                "raise it or use model = 'ideal'"
            )

    def coefficients(self, dt_s: float) -> np.ndarray:
        """(3, 3) the twin's kernel coefficients per surface: [ca, cb, R dt], as JSBSim computes them."""
        coef = np.empty((3, 3))
        for j, (c1, rate) in enumerate(zip(self.lag_1_s(), self.rate_rad_s, strict=True)):
            denom = 2.0 + dt_s * c1  # FGActuator::InitializeLagCoefficients
            coef[j, ACT_CA] = dt_s * c1 / denom
            coef[j, ACT_CB] = (2.0 - dt_s * c1) / denom
            coef[j, ACT_STEP] = dt_s * rate
        return coef


def rewrite_actuators(path: Path, actuators: ActuatorSection) -> None:
    """Replace, in the aircraft file ``path`` (a copy), each surface's ``<pure_gain>`` by an ``<actuator>``.

    The component keeps its name (the surface's ``fcs/*-pos-rad``), input and ``<clipto>``; it
    gains ``<lag>`` and ``<rate_limit>``. Raises ``ValueError`` for a file whose surfaces are not
    plain pass-through gains (it has actuators of its own, or another flight-control layout).
    """
    tree = ET.parse(path)
    found = {}
    for channel in tree.getroot().iter("channel"):
        for comp in channel:
            if comp.get("name") in SURFACE_PROPERTIES:
                found[comp.get("name")] = comp
    for name in SURFACE_PROPERTIES:
        comp = found.get(name)
        gain = None if comp is None else comp.find("gain")
        if comp is None or comp.tag != "pure_gain" or gain is None or float(gain.text) != 1.0:
            raise ValueError(
                f"aircraft.actuators.model = 'first_order' needs {name} to be a pass-through <pure_gain> "
                f"(gain 1) in {path.name}; this aircraft's flight-control system is laid out otherwise: "
                "use model = 'ideal'"
            )
    for name, c1, rate in zip(SURFACE_PROPERTIES, actuators.lag_1_s(), actuators.rate_rad_s, strict=True):
        comp = found[name]
        comp.tag = "actuator"
        comp.remove(comp.find("gain"))
        clip = comp.find("clipto")
        at = list(comp).index(clip) if clip is not None else len(comp)
        for k, (tag, value) in enumerate((("lag", c1), ("rate_limit", rate))):
            el = ET.Element(tag)
            el.text = f" {value!r} "
            comp.insert(at + k, el)
    tree.write(path, encoding="utf-8", xml_declaration=True)
