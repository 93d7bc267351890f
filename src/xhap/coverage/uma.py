"""3GPP TR 38.901 (V17) Table 7.4.1-1 UMa path loss and Table 7.4.2-1 LOS probability.

Distances in metres, carrier frequency ``fc_ghz`` in GHz, heights in metres.
``d3D = sqrt(d2D^2 + (h_BS - h_UT)^2)``. Breakpoint ``d'_BP = 4 h'_BS h'_UT f_c / c`` with
effective heights ``h' = h - h_E`` and ``h_E = 1 m`` (the value the standard uses with
probability 1/(1 + C(d2D, h_UT)); for h_UT = 1.5 m, C = 0, so h_E = 1 m exactly).
"""

from __future__ import annotations

import numpy as np

C_LIGHT = 299_792_458.0


def _d3d(d2d, h_bs, h_ut):
    return np.sqrt(np.asarray(d2d, dtype=np.float64) ** 2 + (h_bs - h_ut) ** 2)


def breakpoint_m(fc_ghz: float, h_bs: float, h_ut: float, h_e: float = 1.0) -> float:
    return 4.0 * (h_bs - h_e) * (h_ut - h_e) * fc_ghz * 1e9 / C_LIGHT


def pathloss_los(d2d, fc_ghz: float = 1.8, h_bs: float = 25.0, h_ut: float = 1.5):
    """UMa LOS path loss in dB (PL1 below the breakpoint, PL2 beyond it)."""
    d2d = np.asarray(d2d, dtype=np.float64)
    d3 = _d3d(d2d, h_bs, h_ut)
    dbp = breakpoint_m(fc_ghz, h_bs, h_ut)
    pl1 = 28.0 + 22.0 * np.log10(d3) + 20.0 * np.log10(fc_ghz)
    pl2 = (28.0 + 40.0 * np.log10(d3) + 20.0 * np.log10(fc_ghz)
           - 9.0 * np.log10(dbp ** 2 + (h_bs - h_ut) ** 2))
    return np.where(d2d <= dbp, pl1, pl2)


def pathloss_nlos(d2d, fc_ghz: float = 1.8, h_bs: float = 25.0, h_ut: float = 1.5,
                  model: str = "standard"):
    """UMa NLOS path loss in dB.

    ``standard``: max(PL_LOS, PL'_NLOS), PL'_NLOS = 13.54 + 39.08 log10 d3D + 20 log10 fc
    - 0.6 (h_UT - 1.5). ``optional``: 32.4 + 20 log10 fc + 30 log10 d3D.
    """
    d3 = _d3d(d2d, h_bs, h_ut)
    if model == "optional":
        return 32.4 + 20.0 * np.log10(fc_ghz) + 30.0 * np.log10(d3)
    if model != "standard":
        raise ValueError(f"unknown NLOS model {model!r}")
    pl_nlos = 13.54 + 39.08 * np.log10(d3) + 20.0 * np.log10(fc_ghz) - 0.6 * (h_ut - 1.5)
    return np.maximum(pathloss_los(d2d, fc_ghz, h_bs, h_ut), pl_nlos)


def los_probability(d2d, h_ut: float = 1.5):
    """UMa LOS probability (Table 7.4.2-1), with C'(h_UT) for h_UT above 13 m."""
    d = np.asarray(d2d, dtype=np.float64)
    c = 0.0 if h_ut <= 13.0 else ((h_ut - 13.0) / 10.0) ** 1.5
    safe = np.maximum(d, 18.0)
    p = (18.0 / safe + np.exp(-safe / 63.0) * (1.0 - 18.0 / safe)) * (
        1.0 + c * 1.25 * (safe / 100.0) ** 3 * np.exp(-safe / 150.0))
    return np.where(d <= 18.0, 1.0, np.minimum(p, 1.0))
