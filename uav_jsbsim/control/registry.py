"""The one table of controller kinds.

Each entry says what the kind is, which reference kinds of a mission it can
follow, whether it reads the ``[mpc]`` settings (and then needs a preview of
the rate reference), whether it compensates the backend's input latency, and
how to build it. The mission loader, the composition root, the comparison
runs and the docs all read this table; nothing else lists controller kinds.

Gains (``[controller.gains]``) are the fields of a class's gains record
(its ``GAINS`` dataclass, e.g. :class:`~uav_jsbsim.control.mpc.RateMPCGains`)
or, for a class without one, its keyword arguments minus the ones the
composition root sets itself: the onboard model, the control period, the
member count, the latency (``input_delay_s``, from the backend's advertised
latency) and the MPC settings (``[mpc]``, :class:`~uav_jsbsim.control.mpc.MPCSettings`).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from functools import partial
from typing import Any

from uav_jsbsim.backends.base import PlantOutputs
from uav_jsbsim.control.base import Controller
from uav_jsbsim.control.di import AttitudeDI, RateDI
from uav_jsbsim.control.indi import RateINDI, RateINDIMPC
from uav_jsbsim.control.mpc import MPCSettings, RateMPC, rate_mpc_from_options
from uav_jsbsim.control.pid import ClassicalAttitude, ClassicalRate
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment

__all__ = [
    "CONTROLLERS",
    "MPC_SETTINGS",
    "WORD_GAINS",
    "ControllerKind",
    "build_controller",
    "controller_kind",
    "gain_defaults",
    "gain_docs_owner",
]

#: Settings that belong to ``[mpc]``, never to ``[controller.gains]``.
MPC_SETTINGS = frozenset(f.name for f in fields(MPCSettings))
#: Set by the composition root, never by a user.
_WIRED = frozenset(
    {
        "self",
        "params",
        "env",
        "n_members",
        "dt_s",
        "input_delay_s",
        "inner",
        "inner_options",
        "mpc",
        "gains",
        "outputs",
    }
)


def gain_defaults(cls: type) -> dict[str, Any]:
    """``[controller.gains]`` names of ``cls`` and their defaults (``inspect.Parameter.empty``: required).

    Read from the fields of ``cls.GAINS`` (its gains record) where it has one,
    from the keyword arguments of ``cls.__init__`` otherwise.
    """
    record = getattr(cls, "GAINS", None)
    if record is not None:
        return {f.name: f.default for f in fields(record)}
    params = inspect.signature(cls.__init__).parameters
    return {n: p.default for n, p in params.items() if n not in _WIRED | MPC_SETTINGS}


def gain_docs_owner(cls: type) -> type:
    """The class whose docstring ``Parameters`` describe the gains of ``cls``."""
    return getattr(cls, "GAINS", None) or cls


def _keywords(*classes: type) -> frozenset[str]:
    names: set[str] = set()
    for cls in classes:
        names |= set(gain_defaults(cls))
    return frozenset(names)


@dataclass(frozen=True)
class ControllerKind:
    """One row of the table.

    Attributes
    ----------
    name : the ``controller.kind`` value
    description : one line for docs and error messages
    references : reference kinds (``reference.kind``) it can follow
    classes : the classes whose gains (see :func:`gain_defaults`) are its gains
    factory : ``factory(params=, env=, n_members=, dt_s=, input_delay_s=, mpc=, gains=)``
        (and ``outputs=`` with ``needs_outputs``)
    uses_mpc : reads ``[mpc]`` and takes a preview of the rate reference
    compensates_latency : predicts the state over the backend's input latency
    needs_outputs : reads the backend's measured outputs
        (:class:`~uav_jsbsim.backends.base.PlantOutputs`, handed over at build time)
    model_free : flies a table-driven aircraft (JSBSim's fleet): needs no parametric
        aerodynamic model (INDI with the control effectiveness identified on the flown FDM;
        the classical kinds with gains from the identified modes,
        :func:`~uav_jsbsim.control.pid.derived_gains`)
    """

    name: str
    description: str
    references: tuple[str, ...]
    classes: tuple[type, ...]
    factory: Callable[..., Controller]
    uses_mpc: bool = False
    compensates_latency: bool = True
    needs_outputs: bool = False
    model_free: bool = False

    @property
    def gain_names(self) -> frozenset[str]:
        """Names accepted in ``[controller.gains]``."""
        return _keywords(*self.classes)


def _rate_mpc(*, params, env, n_members, dt_s, input_delay_s, mpc, gains) -> Controller:
    options = {**mpc, **gains, "input_delay_s": input_delay_s}
    return rate_mpc_from_options(options, params=params, env=env, n_members=n_members, dt_s=dt_s)


def _rate_di(*, params, env, n_members, dt_s, input_delay_s, mpc, gains) -> Controller:
    return RateDI(
        params=params, env=env, n_members=n_members, dt_s=dt_s, input_delay_s=input_delay_s, **gains
    )


def _attitude(inner: str | type) -> Callable[..., Controller]:
    """The outer attitude DI over the rate loop ``inner``: ``"di"``, ``"mpc"`` or an INDI class."""
    outer_names = _keywords(AttitudeDI)

    def build(*, params, env, n_members, dt_s, input_delay_s, mpc, gains, outputs=None) -> Controller:
        outer = {k: v for k, v in gains.items() if k in outer_names}
        inner_opts = {k: v for k, v in gains.items() if k not in outer_names}
        common = {"params": params, "env": env, "n_members": n_members, "dt_s": dt_s}
        if isinstance(inner, type):  # an INDI rate loop, built here on the backend's outputs
            loop = _indi(inner, params, env, n_members, dt_s, input_delay_s, mpc, inner_opts, outputs)
            return AttitudeDI(**common, inner=loop, **outer)
        inner_opts["input_delay_s"] = input_delay_s
        if inner == "mpc":
            inner_opts.update(mpc)
        return AttitudeDI(**common, inner=inner, inner_options=inner_opts, **outer)

    return build


def _classical(cls: type) -> Callable[..., Controller]:
    def build(*, params, env, n_members, dt_s, input_delay_s, mpc, gains) -> Controller:
        record = getattr(cls, "GAINS", None)
        if record is not None:
            return cls(params=params, n_members=n_members, dt_s=dt_s, gains=record(**gains))
        return cls(params=params, n_members=n_members, dt_s=dt_s, **gains)

    return build


def _indi(cls: type, params, env, n_members, dt_s, input_delay_s, mpc, gains, outputs=None) -> Controller:
    common = {"params": params, "env": env, "n_members": n_members, "dt_s": dt_s, "outputs": outputs}
    record = cls.GAINS(**gains)
    if cls is RateINDIMPC:
        return RateINDIMPC(**common, input_delay_s=input_delay_s, mpc=MPCSettings(**mpc), gains=record)
    return cls(**common, input_delay_s=input_delay_s, gains=record)


_RATE_REFS = ("rates", "waypoints")

#: The table: ``controller.kind`` -> entry.
CONTROLLERS: dict[str, ControllerKind] = {
    k.name: k
    for k in (
        ControllerKind(
            "di_mpc",
            "rate tracking: dynamic inversion + MPC with preview",
            _RATE_REFS,
            (RateMPC,),
            _rate_mpc,
            uses_mpc=True,
        ),
        ControllerKind(
            "di",
            "rate tracking: dynamic inversion + proportional rate loop",
            _RATE_REFS,
            (RateDI,),
            _rate_di,
        ),
        ControllerKind(
            "attitude_di",
            "outer PI inversion of phi, theta, beta + DI rate loop",
            ("attitude",),
            (AttitudeDI, RateDI),
            _attitude("di"),
        ),
        ControllerKind(
            "attitude_di_mpc",
            "outer PI inversion of phi, theta, beta + DI + MPC",
            ("attitude",),
            (AttitudeDI, RateMPC),
            _attitude("mpc"),
            uses_mpc=True,
        ),
        ControllerKind(
            "indi_mpc",
            "rate tracking: incremental NDI (measured angular acceleration, G only) + MPC with preview",
            _RATE_REFS,
            (RateINDIMPC,),
            partial(_indi, RateINDIMPC),
            uses_mpc=True,
            needs_outputs=True,
            model_free=True,
        ),
        ControllerKind(
            "indi",
            "rate tracking: incremental NDI + proportional rate loop",
            _RATE_REFS,
            (RateINDI,),
            partial(_indi, RateINDI),
            needs_outputs=True,
            model_free=True,
        ),
        ControllerKind(
            "attitude_indi",
            "outer PI inversion of phi, theta, beta + INDI rate loop",
            ("attitude",),
            (AttitudeDI, RateINDI),
            _attitude(RateINDI),
            needs_outputs=True,
        ),
        ControllerKind(
            "attitude_indi_mpc",
            "outer PI inversion of phi, theta, beta + INDI + MPC",
            ("attitude",),
            (AttitudeDI, RateINDIMPC),
            _attitude(RateINDIMPC),
            uses_mpc=True,
            needs_outputs=True,
        ),
        ControllerKind(
            "classical",
            "successive-loop PID on roll, pitch, sideslip (Beard & McLain ch. 6)",
            ("attitude",),
            (ClassicalAttitude,),
            _classical(ClassicalAttitude),
            compensates_latency=False,
            model_free=True,
        ),
        ControllerKind(
            "classical_rate",
            "PI rate loops on the surfaces",
            _RATE_REFS,
            (ClassicalRate,),
            _classical(ClassicalRate),
            compensates_latency=False,
            model_free=True,
        ),
    )
}


#: ``[controller.gains]`` settings that are words, not numbers (their defaults are strings)
WORD_GAINS = frozenset(
    n
    for k in CONTROLLERS.values()
    for c in k.classes
    for n, d in gain_defaults(c).items()
    if isinstance(d, str)
)


def controller_kind(name: str, *, where: str = "controller.kind") -> ControllerKind:
    """The table entry for ``name``; a ``ValueError`` listing the known kinds otherwise."""
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"{where} = {name!r} is not a controller kind; use one of {', '.join(CONTROLLERS)}"
        ) from None


def build_controller(
    kind: str,
    *,
    params: AircraftParams,
    env: Environment | None,
    n_members: int,
    dt_s: float,
    input_delay_s: float = 0.0,
    mpc: Mapping[str, Any] | None = None,
    gains: Mapping[str, Any] | None = None,
    outputs: PlantOutputs | None = None,
) -> Controller:
    """Build a controller of ``kind``.

    Parameters
    ----------
    params, env : onboard model (may differ from the truth)
    n_members : number of members
    dt_s : control period (s)
    input_delay_s : the backend's input latency (s); used by kinds that compensate it
    mpc : ``[mpc]`` settings (kinds with ``uses_mpc``)
    gains : ``[controller.gains]``; names outside :attr:`ControllerKind.gain_names` are refused
    outputs : the backend's read-only measured outputs, for the kinds with ``needs_outputs``

    Raises
    ------
    ValueError
        For an unknown kind or gain name, or a value the controller refuses.
    """
    entry = controller_kind(kind)
    gains = dict(gains or {})
    unknown = sorted(set(gains) - entry.gain_names)
    if unknown:
        misplaced = [g for g in unknown if g in MPC_SETTINGS]
        hint = f"; {', '.join(misplaced)} belong(s) in [mpc]" if misplaced else ""
        raise ValueError(
            f"controller '{kind}' has no gain(s) {', '.join(unknown)}{hint}; "
            f"it accepts {', '.join(sorted(entry.gain_names))}"
        )
    wired = {"outputs": outputs} if entry.needs_outputs else {}
    return entry.factory(
        params=params,
        env=env,
        n_members=n_members,
        dt_s=dt_s,
        input_delay_s=input_delay_s if entry.compensates_latency else 0.0,
        mpc=dict(mpc or {}) if entry.uses_mpc else {},
        gains=gains,
        **wired,
    )


def preview_steps(controller: Controller) -> int:
    """Columns of rate preview beyond "now" that ``controller`` reads (0 without MPC)."""
    return int(getattr(controller, "preview_steps", 0))
