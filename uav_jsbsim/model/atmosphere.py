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

import numpy as np

R_STAR_J_MOL_K = 8.31432
M_AIR_KG_MOL = 28.9645e-3
G0_M_S2 = 9.80665
R_AIR_J_KG_K = R_STAR_J_MOL_K / M_AIR_KG_MOL
EARTH_RADIUS_1976_M = 6356766.0
# JSBSim's sea-level pressure is 2116.228 psf, i.e. 101325.5447 Pa rather than
# 101325 Pa; we use JSBSim's number so that densities agree to 1e-12.
P_SL_PA = 2116.228 * 47.88025898033584
T_SL_K = 288.15

# Layer base geopotential altitudes (m) and standard temperatures (K). JSBSim's
# table is in ft/degR; these are the same breakpoints in SI.
_H_BASE_M = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0, 84852.0])
_T_BASE_STD_K = np.array([288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65, 186.946])
_LAPSE_K_M = np.diff(_T_BASE_STD_K) / np.diff(_H_BASE_M)
_LAPSE_K_M = np.append(_LAPSE_K_M, 0.0)


def geopotential_altitude_m(h_m: np.ndarray | float) -> np.ndarray:
    """Geopotential altitude (m) of a geometric altitude above mean sea level (m)."""
    h = np.asarray(h_m, dtype=float)
    return h * EARTH_RADIUS_1976_M / (EARTH_RADIUS_1976_M + h)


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


class StandardAtmosphere:
    """1976 standard atmosphere with a temperature offset, as JSBSim computes it.

    Parameters
    ----------
    temperature_offset_K
        Offset added to the standard temperature at every altitude (K), JSBSim's
        ``atmosphere/delta-T`` (which is in degR: 1 K = 1.8 degR).
    """

    def __init__(self, temperature_offset_K: float = 0.0) -> None:
        self.temperature_offset_K = float(temperature_offset_K)
        self._p_base = _base_pressures_pa(self.temperature_offset_K)

    def __getstate__(self) -> dict:
        return {"temperature_offset_K": self.temperature_offset_K}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["temperature_offset_K"])

    def _layer(self, h_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        hg = geopotential_altitude_m(h_m)
        # Below sea level JSBSim extrapolates the first layer.
        idx = np.clip(np.searchsorted(_H_BASE_M, hg, side="right") - 1, 0, len(_H_BASE_M) - 1)
        return hg, idx

    def temperature_K(self, h_m: np.ndarray | float) -> np.ndarray:
        """Static temperature (K) at geometric altitude ``h_m`` above MSL."""
        hg, i = self._layer(h_m)
        return _T_BASE_STD_K[i] + _LAPSE_K_M[i] * (hg - _H_BASE_M[i]) + self.temperature_offset_K

    def pressure_Pa(self, h_m: np.ndarray | float) -> np.ndarray:
        """Static pressure (Pa) at geometric altitude ``h_m`` above MSL."""
        hg, i = self._layer(h_m)
        t_b = _T_BASE_STD_K[i] + self.temperature_offset_K
        lapse = _LAPSE_K_M[i]
        dh = hg - _H_BASE_M[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            safe = np.where(lapse != 0.0, lapse, 1.0)
            p_grad = self._p_base[i] * (t_b / (t_b + lapse * dh)) ** (G0_M_S2 / (R_AIR_J_KG_K * safe))
        p_iso = self._p_base[i] * np.exp(-G0_M_S2 * dh / (R_AIR_J_KG_K * t_b))
        return np.where(lapse != 0.0, p_grad, p_iso)

    def density_kg_m3(self, h_m: np.ndarray | float) -> np.ndarray:
        """Air density (kg/m^3) at geometric altitude ``h_m`` above MSL."""
        return self.pressure_Pa(h_m) / (R_AIR_J_KG_K * self.temperature_K(h_m))
