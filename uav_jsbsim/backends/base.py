"""The backend interface: one object steps N members of one airframe in lockstep."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Backend(ABC):
    """Common interface of :class:`JSBSimBackend` and :class:`TwinBackend`.

    States are ``(N, 12)`` and commands ``(N, 4)`` arrays in the layout of
    :mod:`uav_jsbsim.state` (SI units, local NED mission frame).

    Input timing (both backends): a command passed to :meth:`step` at time t_k is
    the one the flight-control system sees from t_k on; because JSBSim integrates
    first with the accelerations of the previous step, it acts on the motion over
    [t_{k+1}, t_{k+2}]. The twin reproduces this one-step latency by default.
    """

    n_members: int
    dt_s: float
    _steps: int = 0
    #: Steps between writing a command and its first effect on the motion (advertised, so the
    #: wiring never assumes it): JSBSim integrates before it reads inputs, so 1.
    input_delay_steps: int = 1

    @abstractmethod
    def reset(self, x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """Place every member at ``x0`` with command ``u0``; return the state at t = 0."""

    @abstractmethod
    def step(self, u: np.ndarray) -> np.ndarray:
        """Write command ``u`` and advance all members by ``dt_s``; return the new state.

        The returned array is owned by the backend and overwritten on the next
        call: copy it to keep it.
        """

    @abstractmethod
    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The model's state derivative at ``(x, u)`` (for trim and linearisation).

        Does not change the running simulation's state except that a later
        :meth:`reset` is needed (JSBSim re-initialises to evaluate).
        """

    def member_derivatives(self, member: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`derivatives` on member ``member``'s own aircraft (every row of ``x`` is flown by
        it): where members fly different aircraft files; otherwise :meth:`derivatives`."""
        return self.derivatives(x, u)

    @property
    def time_s(self) -> float:
        """Simulation time (s): the steps since the last :meth:`reset` (counted in ``_steps``)."""
        return self._steps * self.dt_s

    @property
    def wind_ned_m_s(self) -> np.ndarray:
        """(N, 3) air velocity over ground (NED, m/s) each member felt at the last step.

        Steady wind + shear + gusts + turbulence, as the backend applied it
        (JSBSim: ``atmosphere/total-wind-*``). Zeros in still air.
        """
        return np.zeros((self.n_members, 3))

    @property
    def turbulence_pqr_rad_s(self) -> np.ndarray:
        """(N, 3) angular velocity of the air (body axes, rad/s) at the last step; zeros if none.

        The aerodynamic damping sees the body rates minus these (JSBSim:
        ``atmosphere/[pqr]-turb-rad_sec``).
        """
        return np.zeros((self.n_members, 3))

    @property
    def specific_force_body_m_s2(self) -> np.ndarray:
        """(N, 3) specific force (body axes, m/s^2) at the last step: the non-gravitational force per
        unit mass, what accelerometers at the CG measure (level flight: about (0, 0, -g))."""
        raise NotImplementedError(f"{type(self).__name__} gives no specific force (the sensors need it)")

    @property
    def angular_acceleration_rad_s2(self) -> np.ndarray:
        """(N, 3) body angular accelerations [p_dot, q_dot, r_dot] (rad/s^2) at the last state.

        The derivative the backend integrates next (JSBSim: ``accelerations/[pqr]dot-rad_sec2``;
        the twin: its own derivative under the command acting now). Read on demand, never in the
        default hot path. NaN where a backend cannot say.
        """
        return np.full((self.n_members, 3), np.nan)

    @property
    def surface_positions_rad(self) -> np.ndarray:
        """(N, 3) surface positions [aileron, elevator, rudder] (rad) acting now (JSBSim: ``fcs/*-pos-rad``).

        NaN where a backend cannot say.
        """
        return np.full((self.n_members, 3), np.nan)

    def surface_positions_into(self, out: np.ndarray) -> np.ndarray:
        """:attr:`surface_positions_rad` written into ``out`` (N, 3) float64, returned (no allocation
        where a backend can say; the INDI kinds read it every tick)."""
        out[:] = self.surface_positions_rad
        return out

    def outputs(self) -> PlantOutputs:
        """A read-only view of the measured outputs, the one thing of a backend a controller may hold."""
        return PlantOutputs(self)

    def warm_up(self) -> None:  # noqa: B027 - optional hook
        """Compile (or load) the kernels :meth:`step` calls, changing no state (:mod:`uav_jsbsim.kernels`)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources (JSBSim executives)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PlantOutputs:
    """Read-only view of a backend's measured outputs, handed to a controller at build time.

    A controller holding it reads measurements, never an FDM handle: it cannot step, reset or
    write anything. :meth:`derivatives` evaluates the flown model (still air), for the
    identification of the control effectiveness (:mod:`uav_jsbsim.analysis.effectiveness`).
    """

    __slots__ = ("_backend",)

    def __init__(self, backend: Backend) -> None:
        self._backend = backend

    @property
    def n_members(self) -> int:
        return self._backend.n_members

    def angular_acceleration_rad_s2(self) -> np.ndarray:
        """(N, 3) measured angular accelerations (rad/s^2): :attr:`Backend.angular_acceleration_rad_s2`."""
        return self._backend.angular_acceleration_rad_s2

    def surface_positions_rad(self) -> np.ndarray:
        """(N, 3) measured surface positions [da, de, dr] (rad), see :attr:`Backend.surface_positions_rad`."""
        return self._backend.surface_positions_rad

    def surface_positions_into(self, out: np.ndarray) -> np.ndarray:
        """The measured surface positions written into ``out`` (N, 3) float64 (C order), returned."""
        return self._backend.surface_positions_into(out)

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The flown model's state derivative (N, 12) at ``(x, u)`` (see :meth:`Backend.derivatives`)."""
        return self._backend.derivatives(x, u)

    def member_derivatives(self, member: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Member ``member``'s flown model's state derivative at ``(x, u)`` (its own aircraft file,
        see :meth:`Backend.member_derivatives`)."""
        return self._backend.member_derivatives(member, x, u)
