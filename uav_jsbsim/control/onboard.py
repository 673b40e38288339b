"""The onboard model that dynamic inversion inverts.

Built from an :class:`~uav_jsbsim.model.params.AircraftParams` and an
:class:`~uav_jsbsim.model.twin.Environment` that may differ from the truth
model (robustness studies give the controller a perturbed copy through
``params.replace(...)``). Every number and formula comes from the twin's own
functions (:func:`~uav_jsbsim.model.twin.angular_acceleration_basis`, i.e.
:func:`~uav_jsbsim.model.twin.rate_dynamics` of the moments of
:func:`~uav_jsbsim.model.twin.aero_forces_moments`, and
:func:`~uav_jsbsim.model.twin.derivatives`); nothing is copied here.

In this model the moments are linear in the surface deflections and the rate
dynamics are affine in the moments, so

    omega_dot = F(x, throttle) + G(x) @ [da, de, dr]

exactly. ``F`` holds the deflection-free moments (static stability, damping,
propeller torque) and the gyroscopic terms; ``G`` is a full 3x3 matrix per
member because p_dot and r_dot couple through Jxz and aileron and rudder both
make roll and yaw moments.
"""

from __future__ import annotations

import numpy as np

from uav_jsbsim._fastnp import clip as fast_clip
from uav_jsbsim.model.params import AircraftParams
from uav_jsbsim.model.twin import Environment, angular_acceleration_basis, clip_command, derivatives
from uav_jsbsim.state import ALPHA, BETA, P, R, Z

#: Without the compiled tick (``path="jit"``, :mod:`uav_jsbsim.control._jit_control`), up to this
#: many members the controllers evaluate the onboard model member by member on Python floats
#: (:meth:`OnboardModel.derivatives_floats` and friends), beyond it on (N,) arrays; both give the
#: same bits, so this decides only the speed (measured crossover on the DI + MPC tick: floats cost
#: ~35 us per member, arrays ~300 us whatever N, for small N).
MAX_MEMBERS_FLOATS = 8


try:  # numpy's batched LAPACK solve without np.linalg.solve's checks (~3 us of Python per call)
    from numpy.linalg import _umath_linalg

    _SOLVE = _umath_linalg.solve
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    _SOLVE = None


def solve_batched(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` of float (N, 3, 3), (N, 3, k) arrays: the same LAPACK call and bits.

    A singular matrix raises :class:`numpy.linalg.LinAlgError` as np.linalg.solve does. The
    compiled tick's :func:`uav_jsbsim.control._jit_control.solve3` rounds as this call does with
    numpy's OpenBLAS.
    """
    if _SOLVE is None:
        return np.linalg.solve(a, b)
    with np.errstate(invalid="call", call=_singular, over="ignore", divide="ignore", under="ignore"):
        return _SOLVE(a, b, signature="dd->d")


def _singular(err: str, flag: int) -> None:
    raise np.linalg.LinAlgError("Singular matrix")


class OnboardModel:
    """Vectorised onboard model of N members (one row per member).

    Parameters
    ----------
    params : aircraft parameters the controller believes in (scalars or (N,) arrays)
    env : environment the controller believes in (density, gravity)
    """

    def __init__(self, params: AircraftParams, env: Environment) -> None:
        self.params = params
        self.env = env
        lo, hi = params.limit_arrays()
        #: (4,) lower and upper command limits (rad, rad, rad, 0..1)
        self.u_min = np.asarray(lo, dtype=float)
        self.u_max = np.asarray(hi, dtype=float)
        # The last derivatives call: (x, clipped u, result). A tick of the attitude
        # loop evaluates the model twice at the same state and command
        # (beta_dot_force_term, then the latency prediction); the second is a copy.
        self._last_derivatives: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        #: the float flavour of the parameters (None with per-member parameter arrays)
        self.floats = None  # the twin's float path is gone (the kernels are the one body)
        self._u_min_l = self.u_min[:3].tolist()
        self._u_max_l = self.u_max[:3].tolist()
        self._last_floats: tuple[list, list, list] | None = None

    def supports_floats(self) -> bool:
        """Whether the float-row methods can be used (every parameter is a scalar)."""
        return self.floats is not None

    def density_kg_m3(self, x: np.ndarray) -> np.ndarray:
        """Air density (kg/m^3), shape (N,), at the members' altitudes."""
        return self.env.atmosphere.density_kg_m3(self.env.altitude_m(x[:, Z]))

    def rate_affine(self, x: np.ndarray, throttle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Affine decomposition of the body-rate dynamics.

        Parameters
        ----------
        x : (N, 12) state
        throttle : (N,) throttle 0..1 (the propeller torque enters the roll moment)

        Returns
        -------
        F : (N, 3) [p_dot, q_dot, r_dot] with zero deflections (rad/s^2)
        G : (N, 3, 3) d omega_dot / d [da, de, dr] (rad/s^2 per rad); column j
            is the effect of a unit deflection of surface j
        """
        # Angular accelerations with zero deflections and with each unit deflection.
        w4 = angular_acceleration_basis(x, throttle, self.params, self.density_kg_m3(x))
        f = w4[0]
        # Moments are linear in the deflections and rate_dynamics is affine in the
        # moments, so each difference is exactly one column of G.
        g = (w4[1:] - f).transpose(1, 2, 0)
        return f, g

    def invert(
        self, x: np.ndarray, v: np.ndarray, throttle: np.ndarray, *, clip: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Dynamic inversion: deflections that make omega_dot equal ``v``.

        Parameters
        ----------
        x : (N, 12) state
        v : (N, 3) desired [p_dot, q_dot, r_dot] (rad/s^2), the virtual input
        throttle : (N,) throttle 0..1
        clip : clip the deflections to the aircraft's limits

        Returns
        -------
        delta : (N, 3) [da, de, dr] (rad) = G^-1 (v - F), clipped if ``clip``
        saturated : (N, 3) bool, which deflections hit a limit
        """
        f, g = self.rate_affine(x, throttle)
        delta = solve_batched(g, (v - f)[:, :, None])[:, :, 0]
        if not clip:
            return delta, np.zeros(delta.shape, dtype=bool)
        clipped = fast_clip(delta, self.u_min[:3], self.u_max[:3])
        return clipped, clipped != delta

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Full state derivative (N, 12) of the onboard model (twin's equations)."""
        u = clip_command(u, self.params)  # as derivatives() does; clipping twice changes nothing
        last = self._last_derivatives
        if (
            last is not None
            and last[0].shape == x.shape
            and last[1].shape == u.shape
            and (last[0] == x).all()
            and (last[1] == u).all()
        ):
            return last[2].copy()
        xdot = derivatives(x, u, self.params, self.env)
        self._last_derivatives = (x.copy(), u, xdot.copy())
        return xdot

    def predict(self, x: np.ndarray, u: np.ndarray, dt_s: float) -> np.ndarray:
        """State ``dt_s`` ahead by one Euler step with command ``u`` held.

        Used to compensate the backends' one-step input latency: the command
        computed now acts from the next step on, when the aircraft has already
        moved under the previous command.
        """
        if dt_s <= 0.0:
            return x
        return x + dt_s * self.derivatives(x, u)

    def beta_dot_force_term(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The part of beta_dot that is not the body-rate kinematics, shape (N,).

        The twin's wind-frame force equation is
        ``beta_dot = p sin(alpha) - r cos(alpha) + (Y + m g2 - FT cos(alpha) sin(beta)) / (m VT)``;
        this returns the last term, evaluated through the twin's ``derivatives``
        (with command ``u``) minus the rate term, so no formula is duplicated.
        """
        xdot = self.derivatives(x, u)
        a = x[:, ALPHA]
        return xdot[:, BETA] - (x[:, P] * np.sin(a) - x[:, R] * np.cos(a))

    # --- The same on float rows (a list of 12 floats per member), for a few members ---------

    def derivatives_floats(self, xl: list[list[float]], ul: list[list[float]]) -> list[list[float]]:
        """Gone with the twin's float path (the kernels are the one body)."""
        raise NotImplementedError("the twin's float path is gone")

    def predict_floats(self, xl: list[list[float]], ul: list[list[float]], dt_s: float) -> list[list[float]]:
        """:meth:`predict` on float rows."""
        if dt_s <= 0.0:
            return xl
        xdot = self.derivatives_floats(xl, ul)
        return [[a + dt_s * b for a, b in zip(xi, di, strict=True)] for xi, di in zip(xl, xdot, strict=True)]

    def rate_affine_floats(self, xl: list[list[float]], throttle: list[float]) -> tuple[list, list]:
        """Gone with the twin's float path (the kernels are the one body)."""
        raise NotImplementedError("the twin's float path is gone")

    def invert_floats(
        self, xl: list[list[float]], v: list[list[float]], throttle: list[float]
    ) -> tuple[list[list[float]], np.ndarray]:
        """:meth:`invert` (clipped) on float rows: the deflections as N lists of 3, and ``saturated``.

        The 3x3 solves go to numpy's batched LAPACK solve as in :meth:`invert`, so
        they give its bits.
        """
        fs, gs = self.rate_affine_floats(xl, throttle)
        rhs = [[[vi[0] - f[0]], [vi[1] - f[1]], [vi[2] - f[2]]] for vi, f in zip(v, fs, strict=True)]
        delta = solve_batched(np.array(gs), np.array(rhs))[:, :, 0].tolist()
        (a0, e0, r0), (a1, e1, r1) = self._u_min_l, self._u_max_l
        clipped, saturated = [], []
        for a, e, r in delta:
            # np.clip(delta, lo, hi) (NaN kept), then "clipped != delta"
            ca = a1 if a > a1 else a0 if a < a0 else a
            ce = e1 if e > e1 else e0 if e < e0 else e
            cr = r1 if r > r1 else r0 if r < r0 else r
            clipped.append([ca, ce, cr])
            saturated.append((ca != a, ce != e, cr != r))
        return clipped, np.array(saturated)

    def beta_dot_force_term_floats(self, xl: list[list[float]], ul: list[list[float]]) -> list[float]:
        """:meth:`beta_dot_force_term` on float rows, one float per member."""
        xdot = self.derivatives_floats(xl, ul)
        a = [xi[ALPHA] for xi in xl]
        sa, ca = np.sin(a).tolist(), np.cos(a).tolist()
        return [di[BETA] - (xi[P] * s - xi[R] * c) for xi, di, s, c in zip(xl, xdot, sa, ca, strict=True)]
