"""One air mass for the formation: a frozen Dryden turbulence field of random Fourier modes.

Every member flies through the same field: the gust at a point r at time t is the field at
r - W t (Taylor's frozen-turbulence hypothesis, W the mean wind the field is advected with), so
two members feel correlated gusts as far as they are close, and a member in trail meets the
leader's gusts a separation / airspeed later.

The field is a sum of M random Fourier modes (Kraichnan 1970, "Diffusion by a random velocity
field", Phys. Fluids 13)::

    u(p) = sigma * sum_n A_n q_n cos(k_n . p / L + phi_n)

with, per mode, a wavevector k_n of random direction (uniform on the sphere), a unit amplitude
vector q_n normal to it (uniform on that circle: the field is divergence-free), a phase phi_n
uniform in [0, 2 pi). The wavenumbers are stratified: the normalised wavenumber axis kL is cut
into M bins (the first [0, 0.02], then half by energy and half by decade up to a wavelength of
``LAMBDA_MIN_M``, :func:`bin_edges`), one mode per bin drawn from the Dryden energy spectrum
restricted to its bin,

    E(k) = (8 sigma^2 L / pi) (kL)^4 / (1 + (kL)^2)^3,

with A_n^2 = 6 times the bin's share of the spectrum's energy. For any M the ensemble of fields
then has exactly the covariance of isotropic turbulence with that spectrum, whose longitudinal
and transverse correlations are Dryden's f(r) = e^(-r/L) and g(r) = (1 - r/2L) e^(-r/L)
(Batchelor 1953; MIL-F-8785C 3.7.2's Dryden form is the one-dimensional spectrum of this field
seen along a straight path). The cut at ``LAMBDA_MIN_M`` drops 0.03 % of the variance at
L = 533 m; the amplitudes are rescaled so that sigma is exact.

Why modes and not a grid: a grid (an FFT box advected with the wind) must resolve the span
(metres) over the formation's whole path (kilometres): 10^8 nodes or tiles regenerated as the
formation advances, and interpolation that smooths the spectrum's tail. The modes cost O(M)
memory whatever the area, O(M) per member and sample (linear in the members, nothing of N^2),
evaluate the field exactly at any point (a member's wing tips too), and give the exact
correlations at any separation. What they give up: one realisation of M = 64 modes is only
approximately Gaussian, and its sample spectrum is lumpier than a grid's.

Intensities and scale lengths are MIL-F-8785C's (the kernels' :func:`dryden_scales`): sigma_u
(= sigma_v) and sigma_w follow each member's altitude at every sample; the scale lengths L_u
(= L_v) and L_w are those of the formation's mean altitude at the reset (a frozen field has one
scale; evaluating it with a scale that changes along a climb would sweep the air past the
aircraft). The field fades in as (1 - cos(pi t / T)) / 2 over the first ``FADE_IN_S`` = 5 s of
a run: the aircraft start trimmed in the mean wind, not with a step of several m/s in their
air-relative velocity (JSBSim's own filters start at rest too). Below 1000 ft, where
L_w < L_u, the horizontal components are evaluated with L_u and the vertical one with L_w
(the same modes).
"""

from __future__ import annotations

import math

import numpy as np

from uav_jsbsim.model import _jit_air
from uav_jsbsim.model._jit_air import (
    FZ_FADE,
    FZ_INV_LH,
    FZ_INV_LV,
    FZ_SPAN,
    FZ_T_PREV,
    FZ_WD,
    FZ_WN,
    N_FROZEN,
)

__all__ = [
    "DEFAULT_MODES",
    "FADE_IN_S",
    "LAMBDA_MIN_M",
    "TurbulenceField",
    "bin_edges",
    "dryden_energy_cdf",
    "field_modes",
    "field_seed",
]

#: number of Fourier modes of the field
DEFAULT_MODES = 64
#: the field fades in over the first seconds of a run (s): the aircraft start in the mean wind
FADE_IN_S = 5.0
#: the shortest wavelength of the field, m (the spectrum beyond is cut)
LAMBDA_MIN_M = 0.5
#: the end of the first wavenumber bin, in kL
_FIRST_BIN_KL = 0.02
#: the spawn key that derives the field's seed from the mission's (members use 0, 1, 2, ...)
_FIELD_SPAWN_KEY = 2**32


def field_seed(root_seed: int) -> int:
    """The shared field's seed from a mission's root seed (its own branch of the seed tree)."""
    ss = np.random.SeedSequence(int(root_seed), spawn_key=(_FIELD_SPAWN_KEY,))
    return int(ss.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF)


def dryden_energy_cdf(kl: np.ndarray | float) -> np.ndarray:
    """Share of the Dryden energy spectrum's variance below the normalised wavenumber kL.

    F(x) = (16 / 3 pi) [3/8 atan x - x (5 x^2 + 3) / (8 (1 + x^2)^2)], the integral of
    E(k) / (3 sigma^2 / 2) with E(k) = (8 sigma^2 L / pi) (kL)^4 / (1 + (kL)^2)^3.
    """
    x = np.asarray(kl, dtype=float)
    return (
        16.0 / (3.0 * math.pi) * (0.375 * np.arctan(x) - x * (5.0 * x * x + 3.0) / (8.0 * (1.0 + x * x) ** 2))
    )


def _inverse_cdf(u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """kL with F(kL) = u within [lo, hi] (bisection on a log scale above 0)."""
    a, b = lo.copy(), hi.copy()
    for _ in range(80):
        mid = np.where(a > 0.0, np.sqrt(np.maximum(a, 1e-300) * b), 0.5 * b)
        below = dryden_energy_cdf(mid) < u
        a, b = np.where(below, mid, a), np.where(below, b, mid)
    return 0.5 * (a + b)


def bin_edges(kl_max: float, n_modes: int) -> np.ndarray:
    """The M + 1 edges (in kL) of the modes' wavenumber bins: [0, 0.02], then equally spaced in
    s(kL) = (F(kL) + log(kL / 0.02) / log(kL_max / 0.02)) / 2 up to ``kl_max``: half the modes
    where the energy is (the correlations at the formation's separations), half spread over the
    decades of the spectrum's tail (the gusts over a span, the high frequencies)."""
    grid = np.geomspace(_FIRST_BIN_KL, kl_max, 4000)
    f = dryden_energy_cdf(grid)
    s = 0.5 * ((f - f[0]) / (f[-1] - f[0]) + np.log(grid / _FIRST_BIN_KL) / math.log(kl_max / _FIRST_BIN_KL))
    inner = np.interp(np.linspace(0.0, 1.0, n_modes), s, grid)
    inner[0], inner[-1] = _FIRST_BIN_KL, kl_max
    return np.concatenate([[0.0], inner])


def field_modes(seed: int, length_m: float, n_modes: int = DEFAULT_MODES) -> np.ndarray:
    """The (M, 7) modes of a unit-intensity field: k L (NED), phase, amplitude vector (NED).

    ``length_m``: the largest scale length the field is evaluated with (it sets where the
    spectrum is cut, at a wavelength of :data:`LAMBDA_MIN_M`).
    """
    if n_modes < 2:
        raise ValueError(f"the field needs at least 2 modes, got {n_modes}")
    rng = np.random.Generator(np.random.PCG64(int(seed)))
    kl_max = max(2.0 * math.pi * float(length_m) / LAMBDA_MIN_M, 10.0 * _FIRST_BIN_KL)
    edges = bin_edges(kl_max, n_modes)
    f_edges = dryden_energy_cdf(edges)
    share = np.diff(f_edges) / f_edges[-1]  # the cut spectrum rescaled to the full variance
    u = f_edges[:-1] + rng.random(n_modes) * np.diff(f_edges)
    kl = _inverse_cdf(u, edges[:-1], edges[1:])
    # random directions: k uniform on the sphere, q uniform on the circle normal to it
    cz = 2.0 * rng.random(n_modes) - 1.0
    az = 2.0 * math.pi * rng.random(n_modes)
    sz = np.sqrt(1.0 - cz * cz)
    khat = np.stack([sz * np.cos(az), sz * np.sin(az), cz], axis=1)
    e1 = np.stack([-np.sin(az), np.cos(az), np.zeros(n_modes)], axis=1)  # normal to khat
    e2 = np.cross(khat, e1)
    alpha = 2.0 * math.pi * rng.random(n_modes)
    q = np.cos(alpha)[:, None] * e1 + np.sin(alpha)[:, None] * e2
    phase = 2.0 * math.pi * rng.random(n_modes)
    amp = np.sqrt(6.0 * share)
    return np.ascontiguousarray(np.hstack([khat * kl[:, None], phase[:, None], q * amp[:, None]]))


class TurbulenceField:
    """The shared frozen turbulence field of one mission, sampled at each member.

    Parameters
    ----------
    table : the Dryden kernels' table (:func:`uav_jsbsim.model.environment.dryden_table`):
        the severity's intensities and the span b
    seed : the field's seed (:func:`field_seed` of the mission seed)
    h_ref_m : altitude above MSL of the mission frame's origin (z = 0), m
    n_modes : number of Fourier modes

    :meth:`reset` fixes the scale lengths at the members' mean altitude and the mean wind the
    field moves with; :meth:`gusts_ned`
    gives the gust (NED, m/s) at states' positions at a time, statelessly (what JSBSim is fed,
    what ``uav-jsbsim air`` prints); :meth:`sample` the wind and the rates of a flight (its q_g,
    r_g filters carry state from sample to sample).
    """

    def __init__(
        self,
        table: np.ndarray,
        seed: int,
        *,
        h_ref_m: float,
        n_modes: int = DEFAULT_MODES,
    ) -> None:
        self.table = np.ascontiguousarray(table, dtype=np.float64)
        self.seed = int(seed)
        self.h_ref_m = float(h_ref_m)
        self.n_modes = int(n_modes)
        self.frozen = np.zeros(N_FROZEN)
        self.frozen[FZ_FADE] = FADE_IN_S
        self.frozen[FZ_SPAN] = self.table[2, _jit_air.T_B]
        self.modes = np.zeros((self.n_modes, 7))
        self._length_m: float | None = None
        self.qr = np.zeros((4, 0))

    def scale_lengths_m(self, altitude_m: float) -> tuple[float, float]:
        """(L_u, L_w) at an altitude above MSL (m), MIL-F-8785C 3.7.2."""
        _s_u, _s_w, l_u, l_w = _jit_air.dryden_scales(float(altitude_m), self.table)
        return l_u, l_w

    def reset(self, x0: np.ndarray, advection_ned_m_s: np.ndarray | tuple[float, float, float]) -> None:
        """Fix the scale lengths at the members' mean altitude (states (N, 12)) and the field's
        advection velocity (NED, m/s); restart the rates' filters."""
        self.frozen[FZ_WN : FZ_WD + 1] = advection_ned_m_s
        l_u, l_w = self.scale_lengths_m(self.h_ref_m - float(np.mean(x0[:, 2])))
        if self._length_m != l_u:  # the same modes for the same seed and scale
            self.modes = field_modes(self.seed, l_u, self.n_modes)
            self._length_m = l_u
        self.frozen[FZ_INV_LH], self.frozen[FZ_INV_LV] = 1.0 / l_u, 1.0 / l_w
        self.frozen[FZ_T_PREV] = 0.0
        self.qr = np.zeros((4, x0.shape[0]))

    def gusts_ned(self, t_s: float, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) the field's gust (NED, m/s) at the positions of the states ``x`` (N, >= 3) at ``t_s``."""
        if self._length_m is None:
            raise RuntimeError("TurbulenceField.gusts_ned before reset")
        out = np.empty((x.shape[0], 3)) if out is None else out
        _jit_air.field_gusts(float(t_s), x, self.h_ref_m, self.table, self.modes, self.frozen, out)
        return out

    def sample(
        self, t_s: float, x: np.ndarray, field: np.ndarray, gusts: np.ndarray, out: np.ndarray
    ) -> None:
        """The wind (``out[0]``, N x 3 NED m/s, with the mean wind of the wind field's ``field`` row and
        ``gusts``) and the turbulence rates (``out[1]``, body rad/s) at ``t_s`` for states ``x``."""
        if self._length_m is None:
            raise RuntimeError("TurbulenceField.sample before reset")
        _jit_air.shared_field_sample(
            float(t_s), x, field, gusts, self.table, self.modes, self.frozen, self.qr, out
        )

    def warm_up(
        self, x: np.ndarray, field: np.ndarray | None = None, gusts: np.ndarray | None = None
    ) -> None:
        """Compile (or load) the kernel :meth:`gusts_ned` calls, and :meth:`sample`'s when given a wind
        field's row and gusts, on copies: the field's state is untouched."""
        frozen = self.frozen.copy()
        frozen[FZ_INV_LH] = frozen[FZ_INV_LV] = 1.0 / 500.0
        modes = np.zeros((2, 7))
        out = np.zeros((2, x.shape[0], 3))
        _jit_air.dryden_scales(1000.0, self.table)  # the reset's scale lengths
        _jit_air.field_gusts(0.005, x, self.h_ref_m, self.table, modes, frozen, out[0])
        if field is not None:
            qr = np.zeros((4, x.shape[0]))
            _jit_air.shared_field_sample(0.005, x, field.copy(), gusts, self.table, modes, frozen, qr, out)
