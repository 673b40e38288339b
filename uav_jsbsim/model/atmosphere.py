"""U.S. Standard Atmosphere 1976, computed the way JSBSim's FGStandardAtmosphere does.

Same layer table (geopotential altitude), same geopotential conversion (radius
6356766 m of the 1976 standard), same constants (R* = 8.31432 J/(mol K),
M = 28.9645 g/mol, g0 = 9.80665 m/s^2), and the same treatment of a
temperature offset: the offset is added to every layer temperature and the
pressure at each layer base is recomputed hydrostatically, so a warmer day has
a higher pressure aloft. Sea-level pressure is JSBSim's 2116.228 psf. Dry air.

Everything is vectorised over altitude; SI units (m, K, Pa, kg/m^3).
"""

from __future__ import annotations

import bisect
import numbers

import numpy as np

from uav_jsbsim.errors import UserError

R_STAR_J_MOL_K = 8.31432
M_AIR_KG_MOL = 28.9645e-3
G0_M_S2 = 9.80665
R_AIR_J_KG_K = R_STAR_J_MOL_K / M_AIR_KG_MOL
EARTH_RADIUS_1976_M = 6356766.0
# JSBSim's sea-level pressure is 2116.228 psf, i.e. 101325.5447 Pa rather than
# 101325 Pa; we use JSBSim's number so that densities agree to 1e-12.
P_SL_PA = 2116.228 * 47.88025898033584
T_SL_K = 288.15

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


def check_altitude(h_m: float, where: str = "altitude") -> float:
    """``h_m`` (m above MSL) as a float, or a UserError naming ``where`` and :data:`ALTITUDE_RANGE_M`."""
    lo, hi = ALTITUDE_RANGE_M
    if isinstance(h_m, bool) or not isinstance(h_m, numbers.Real) or not lo <= h_m <= hi:
        raise UserError(
            f"{where} = {h_m!r} m is outside [{lo:g}, {hi:g}] m above MSL, the range of the "
            "1976 standard atmosphere that JSBSim and the twin model"
        )
    return float(h_m)


def check_temperature_offset(dT_K: float, where: str = "temperature offset") -> float:
    """``dT_K`` as a float, or a UserError naming ``where`` and :data:`TEMPERATURE_OFFSET_RANGE_K`."""
    lo, hi = TEMPERATURE_OFFSET_RANGE_K
    if isinstance(dT_K, bool) or not isinstance(dT_K, numbers.Real) or not lo <= dT_K <= hi:
        raise UserError(
            f"{where} = {dT_K!r} K is outside [{lo:g}, {hi:g}] K (Earth's recorded extremes are "
            "about ISA - 81 K and ISA + 41 K)"
        )
    return float(dT_K)


# Layer base geopotential altitudes (m) and standard temperatures (K). JSBSim's
# table is in ft/degR; these are the same breakpoints in SI.
_H_BASE_M = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0, 84852.0])
_T_BASE_STD_K = np.array([288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65, 186.946])
_LAPSE_K_M = np.diff(_T_BASE_STD_K) / np.diff(_H_BASE_M)
_LAPSE_K_M = np.append(_LAPSE_K_M, 0.0)
_RADIUS_1976 = np.asarray(EARTH_RADIUS_1976_M)  # 0-d: numpy's cheapest operand for arrays


def geopotential_altitude_m(h_m: np.ndarray | float) -> np.ndarray:
    """Geopotential altitude (m) of a geometric altitude above mean sea level (m)."""
    h = np.asarray(h_m, dtype=float)
    if h.ndim == 0:
        h = h[()]  # a numpy scalar: Python floats are its cheapest operands
        return h * EARTH_RADIUS_1976_M / (EARTH_RADIUS_1976_M + h)
    return h * _RADIUS_1976 / (_RADIUS_1976 + h)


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


# The tables as Python lists, for bisect and the per-layer branches.
_H_BASE_LIST = _H_BASE_M.tolist()
_T_BASE_STD_LIST = _T_BASE_STD_K.tolist()
_LAPSE_LIST = _LAPSE_K_M.tolist()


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
        # Per layer, the numbers of the single-layer fast path's formulas, as 0-d
        # arrays (numpy's cheapest operands for arrays) and as np.float64 (for scalars).
        dT = self.temperature_offset_K
        layers = []
        for h_b, t_std, lapse, p_b in zip(
            _H_BASE_LIST, _T_BASE_STD_LIST, _LAPSE_LIST, self._p_base, strict=True
        ):
            exponent = G0_M_S2 / (R_AIR_J_KG_K * lapse) if lapse != 0.0 else 0.0
            t_b = t_std + dT
            layers.append(
                (h_b, t_std, lapse, t_b, p_b, exponent, R_AIR_J_KG_K * t_b, dT, -G0_M_S2, R_AIR_J_KG_K)
            )
        self._layers_0d = [tuple(np.asarray(v, dtype=float) for v in layer) for layer in layers]
        self._layers_scalar = [tuple(np.float64(v) for v in layer) for layer in layers]
        self._layers_float = [tuple(float(v) for v in layer) for layer in layers]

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
        """Temperature (K), pressure (Pa) and density (kg/m^3) at ``h_m`` (m above MSL), in one pass."""
        hg = geopotential_altitude_m(h_m)
        if hg.size == 0:
            return self._any_layers(hg)
        # Usually all members are in one layer: then its constants are scalars and only
        # its branch (gradient or isothermal) is evaluated. With a NaN, lo is NaN and
        # the general path handles it.
        lo, hi = (hg.item(), hg.item()) if hg.size == 1 else (hg.min().item(), hg.max().item())
        i = max(bisect.bisect_right(_H_BASE_LIST, lo) - 1, 0)  # below MSL: the first layer
        if lo == lo and i == max(bisect.bisect_right(_H_BASE_LIST, hi) - 1, 0):
            return self._one_layer(hg, i)
        return self._any_layers(hg)

    def density_floats(self, h_m: list[float]) -> list[float]:
        """:meth:`density_kg_m3` of a list of altitudes (m above MSL), as a list: the same bits.

        For a few members, where numpy's cost per call dominates: the arithmetic of
        the single-layer path on Python floats, with one numpy ``power`` (or ``exp``)
        call on all of them, as the array path makes.
        """
        r = EARTH_RADIUS_1976_M
        hg = [h * r / (r + h) for h in h_m]
        lo = hi = hg[0]
        for h in hg:
            if h < lo:
                lo = h
            elif h > hi:
                hi = h
            elif h != h:  # NaN: the general path says what it makes of it
                lo = h
                break
        i = max(bisect.bisect_right(_H_BASE_LIST, lo) - 1, 0)
        if lo != lo or i != max(bisect.bisect_right(_H_BASE_LIST, hi) - 1, 0):
            return self.temperature_pressure_density(np.array(h_m, dtype=float))[2].tolist()
        h_b, t_std, lapse, t_b, p_b, exponent, r_t_b, d_t, minus_g0, r_air = self._layers_float[i]
        dh = [h - h_b for h in hg]
        if _LAPSE_LIST[i] != 0.0:
            ratio = np.power([t_b / (t_b + lapse * d) for d in dh], exponent).tolist()
        else:
            ratio = np.exp([minus_g0 * d / r_t_b for d in dh]).tolist()
        return [p_b * f / (r_air * (t_std + lapse * d + d_t)) for f, d in zip(ratio, dh, strict=True)]

    def _one_layer(self, hg: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        layers = self._layers_0d if isinstance(hg, np.ndarray) else self._layers_scalar
        h_b, t_std, lapse, t_b, p_b, exponent, r_t_b, d_t, minus_g0, r_air = layers[i]
        dh = hg - h_b
        temperature = t_std + lapse * dh + d_t
        if _LAPSE_LIST[i] != 0.0:
            # np.power, not **: on a numpy scalar ** is the C library's pow, which can
            # differ in the last bit from numpy's (used for arrays, and here).
            pressure = p_b * np.power(t_b / (t_b + lapse * dh), exponent)
        else:
            pressure = p_b * np.exp(minus_g0 * dh / r_t_b)
        return temperature, pressure, pressure / (r_air * temperature)

    def _any_layers(self, hg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(_H_BASE_M, hg, side="right") - 1, 0, len(_H_BASE_M) - 1)
        lapse = _LAPSE_K_M[i]
        dh = hg - _H_BASE_M[i]
        temperature = _T_BASE_STD_K[i] + lapse * dh + self.temperature_offset_K
        t_b = _T_BASE_STD_K[i] + self.temperature_offset_K
        with np.errstate(divide="ignore", invalid="ignore"):
            safe = np.where(lapse != 0.0, lapse, 1.0)
            p_grad = self._p_base[i] * (t_b / (t_b + lapse * dh)) ** (G0_M_S2 / (R_AIR_J_KG_K * safe))
        p_iso = self._p_base[i] * np.exp(-G0_M_S2 * dh / (R_AIR_J_KG_K * t_b))
        pressure = np.where(lapse != 0.0, p_grad, p_iso)
        return temperature, pressure, pressure / (R_AIR_J_KG_K * temperature)
