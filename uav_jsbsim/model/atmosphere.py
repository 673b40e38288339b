"""U.S. Standard Atmosphere 1976, computed the way JSBSim's FGStandardAtmosphere does.

Same layer table (geopotential altitude), same geopotential conversion (radius
6356766 m of the 1976 standard), same constants (R* = 8.31432 J/(mol K),
M = 28.9645 g/mol, g0 = 9.80665 m/s^2), and the same treatment of a
temperature offset: the offset is added to every layer temperature and the
pressure at each layer base is recomputed hydrostatically, so a warmer day has
a higher pressure aloft. Sea-level pressure is JSBSim's 2116.228 psf. Dry air.

The formulas are one kernel (:func:`temperature_pressure_density_at`);
the methods here take arrays of altitudes. SI units (m, K, Pa, kg/m^3).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from uav_jsbsim.errors import UserError
from uav_jsbsim.kernels import kernel
from uav_jsbsim.kernels.scalar import div, exp

R_STAR_J_MOL_K = 8.31432
M_AIR_KG_MOL = 28.9645e-3
G0_M_S2 = 9.80665
R_AIR_J_KG_K = R_STAR_J_MOL_K / M_AIR_KG_MOL
EARTH_RADIUS_1976_M = 6356766.0
# JSBSim's sea-level pressure is 2116.228 psf, i.e. 101325.5447 Pa rather than
# 101325 Pa; we use JSBSim's number so that densities agree to 1e-12.
P_SL_PA = 2116.228 * 47.88025898033584

#: Geometric altitudes (m above MSL) where the model is the 1976 standard: its tables run
#: from -5 km to 86 km (U.S. Standard Atmosphere, 1976, NOAA-S/T 76-1562, Table I); above
#: 86 km both this module and JSBSim continue the last layer isothermally, which is not
#: the standard any more.
ALTITUDE_RANGE_M = (-5000.0, 86000.0)
#: Temperature offsets (K) accepted. Earth's recorded surface extremes are about
#: ISA - 81 K (Vostok, -89.2 C at 3488 m) and ISA + 41 K (Death Valley, 56.7 C); this
#: range holds both with a margin. JSBSim 1.3 caps a lower offset (it keeps the coldest
#: layer, 186.946 K, above 1 K: FGStandardAtmosphere::SetTemperatureBias), prints a
#: warning on stdout and flies the capped air, so an offset below -185.9 K can never be
#: honoured.
TEMPERATURE_OFFSET_RANGE_K = (-100.0, 60.0)


def _number_within(value: float, bounds: tuple[float, float], where: str, unit: str, why: str) -> float:
    """``value`` as a float, or a UserError: ``<where> = <value> <unit> is outside [lo, hi] <unit><why>``."""
    lo, hi = bounds
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not lo <= value <= hi:
        raise UserError(f"{where} = {value!r} {unit} is outside [{lo:g}, {hi:g}] {unit}{why}")
    return float(value)


def check_altitude(h_m: float, where: str = "altitude") -> float:
    """``h_m`` (m above MSL) as a float, or a UserError naming ``where`` and :data:`ALTITUDE_RANGE_M`."""
    why = " above MSL, the range of the 1976 standard atmosphere that JSBSim and the twin model"
    return _number_within(h_m, ALTITUDE_RANGE_M, where, "m", why)


def check_temperature_offset(dT_K: float, where: str = "temperature offset") -> float:
    """``dT_K`` as a float, or a UserError naming ``where`` and :data:`TEMPERATURE_OFFSET_RANGE_K`."""
    why = " (Earth's recorded extremes are about ISA - 81 K and ISA + 41 K)"
    return _number_within(dT_K, TEMPERATURE_OFFSET_RANGE_K, where, "K", why)


# Layer base geopotential altitudes (m) and standard temperatures (K). JSBSim's
# table is in ft/degR; these are the same breakpoints in SI.
_H_BASE_M = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0, 84852.0])
_T_BASE_STD_K = np.array([288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65, 186.946])
_LAPSE_K_M = np.diff(_T_BASE_STD_K) / np.diff(_H_BASE_M)
_LAPSE_K_M = np.append(_LAPSE_K_M, 0.0)


def _base_pressures_pa(dT_K: float) -> np.ndarray:
    """Pressure at each layer base for a temperature offset (JSBSim recomputes these)."""
    p = np.empty_like(_H_BASE_M)
    p[0] = P_SL_PA
    for i in range(len(_H_BASE_M) - 1):
        t_b = _T_BASE_STD_K[i] + dT_K
        dh = _H_BASE_M[i + 1] - _H_BASE_M[i]
        lapse = _LAPSE_K_M[i]
        if lapse != 0.0:
            p[i + 1] = p[i] * (t_b / (t_b + lapse * dh)) ** (G0_M_S2 / (R_AIR_J_KG_K * lapse))
        else:
            p[i + 1] = p[i] * np.exp(-G0_M_S2 * dh / (R_AIR_J_KG_K * t_b))
    return p


@kernel
def temperature_pressure_density_at(h_m: float, layers: np.ndarray) -> tuple[float, float, float]:
    """Temperature (K), pressure (Pa), density (kg/m^3) at geometric altitude ``h_m`` (m MSL).

    Geopotential altitude ``hg = h R / (R + h)``; in the layer with base ``hb``, base temperature
    ``Tb`` and lapse ``L``: ``T = Tb + L (hg - hb)``, ``p = pb (Tb / T)^(g0 / (R L))`` (``L != 0``) or
    ``pb exp(-g0 (hg - hb) / (R Tb))``; ``rho = p / (R T)`` (U.S. Standard Atmosphere 1976, eqs. 18,
    23, 33a, 33b, 42). ``layers``: :func:`layer_table`. Below MSL the first layer continues.
    """
    hg = div(h_m * EARTH_RADIUS_1976_M, EARTH_RADIUS_1976_M + h_m)
    i = 0
    while i < layers.shape[0] - 1 and hg >= layers[i + 1, 0]:
        i += 1
    d = hg - layers[i, 0]
    t_b, lapse, p_b = layers[i, 1], layers[i, 2], layers[i, 3]
    temperature = t_b + lapse * d
    if lapse != 0.0:
        ratio = div(t_b, temperature)
        pressure = p_b * ratio ** layers[i, 4] if ratio >= 0.0 else math.nan
    else:
        pressure = p_b * exp(div(-G0_M_S2 * d, R_AIR_J_KG_K * t_b))
    return temperature, pressure, div(pressure, R_AIR_J_KG_K * temperature)


@kernel
def density(h_m: float, layers: np.ndarray) -> float:
    """Air density (kg/m^3) at altitude ``h_m`` (m MSL): :func:`temperature_pressure_density_at`."""
    return temperature_pressure_density_at(h_m, layers)[2]


@kernel
def atmosphere_rows(h_m: np.ndarray, layers: np.ndarray, out: np.ndarray) -> None:
    """:func:`temperature_pressure_density_at` of every altitude ``h_m`` (n,) into ``out`` (3, n)."""
    for i in range(h_m.shape[0]):
        out[0, i], out[1, i], out[2, i] = temperature_pressure_density_at(h_m[i], layers)


def layer_table(atmosphere: StandardAtmosphere) -> np.ndarray:
    """(8, 5) per-layer numbers of ``atmosphere`` for the density kernel.

    Columns: base geopotential altitude (m), base temperature with the offset (K), lapse rate
    (K/m), base pressure (Pa), the exponent g0 / (R lapse) (0 in isothermal layers).
    """
    return atmosphere.layers


class StandardAtmosphere:
    """1976 standard atmosphere with a temperature offset, as JSBSim computes it.

    Parameters
    ----------
    temperature_offset_K
        Offset added to the standard temperature at every altitude (K), JSBSim's
        ``atmosphere/delta-T`` (which is in degR: 1 K = 1.8 degR).
    """

    def __init__(self, temperature_offset_K: float = 0.0) -> None:
        self.temperature_offset_K = check_temperature_offset(temperature_offset_K, "temperature_offset_K")
        self._p_base = _base_pressures_pa(self.temperature_offset_K)
        with np.errstate(divide="ignore"):
            exponent = np.where(_LAPSE_K_M != 0.0, G0_M_S2 / (R_AIR_J_KG_K * _LAPSE_K_M), 0.0)
        #: the layer table of :func:`layer_table`
        self.layers = np.ascontiguousarray(
            np.stack(
                [_H_BASE_M, _T_BASE_STD_K + self.temperature_offset_K, _LAPSE_K_M, self._p_base, exponent], 1
            )
        )

    def __getstate__(self) -> dict:
        return {"temperature_offset_K": self.temperature_offset_K}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["temperature_offset_K"])

    def temperature_K(self, h_m: np.ndarray | float) -> np.ndarray:
        """Static temperature (K) at geometric altitude ``h_m`` above MSL."""
        return self.temperature_pressure_density(h_m)[0]

    def pressure_Pa(self, h_m: np.ndarray | float) -> np.ndarray:
        """Static pressure (Pa) at geometric altitude ``h_m`` above MSL."""
        return self.temperature_pressure_density(h_m)[1]

    def density_kg_m3(self, h_m: np.ndarray | float) -> np.ndarray:
        """Air density (kg/m^3) at geometric altitude ``h_m`` above MSL."""
        return self.temperature_pressure_density(h_m)[2]

    def temperature_pressure_density(
        self, h_m: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Temperature (K), pressure (Pa) and density (kg/m^3) at ``h_m`` (m above MSL), in one pass.

        Arrays of the shape of ``h_m`` (0-d for a scalar), from the kernel
        :func:`temperature_pressure_density_at`.
        """
        h = np.asarray(h_m, dtype=float)
        flat = np.ascontiguousarray(h.reshape(-1))
        out = np.empty((3, flat.shape[0]))
        atmosphere_rows(flat, self.layers, out)
        return out[0].reshape(h.shape), out[1].reshape(h.shape), out[2].reshape(h.shape)
