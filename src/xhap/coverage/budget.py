"""Link budget, coverage probability (paper Eq. 32) and the cell-edge distance d_max."""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr

from ..config import CoverageConfig
from ..errors import XhapError
from ..numerics import bisect_edge
from .uma import los_probability, pathloss_los, pathloss_nlos

BOLTZMANN_DBM_HZ = -174.0  # kT at 290 K in dBm/Hz


def noise_floor_dbm(cov: CoverageConfig) -> float:
    """Receiver noise floor: the paper's stated -90 dBm (``paper``), or kTB + NF (``ktb``,
    -174 + 10 log10 B + NF, about -94 dBm for 20 MHz and 7 dB)."""
    if cov.noise_floor == "ktb":
        return BOLTZMANN_DBM_HZ + 10.0 * math.log10(cov.bandwidth_hz) + cov.noise_figure_db
    return cov.noise_floor_dbm


def pl_max_db(snr_req_db: float, cov: CoverageConfig) -> float:
    """PL_max = Ptx + Gtx + Grx - (N + SNR_req)  (paper Eq. 31)."""
    return cov.ptx_dbm + cov.gtx_dbi + cov.grx_dbi - (noise_floor_dbm(cov) + snr_req_db)


def coverage_probability(d2d, snr_req_db: float, cov: CoverageConfig):
    """p_cov(d) = p_LOS Phi((PL_max - PL_LOS)/s_LOS) + (1 - p_LOS) Phi((PL_max - PL_NLOS)/s_NLOS).
    """
    pmax = pl_max_db(snr_req_db, cov)
    p_los = los_probability(d2d, cov.h_ut_m)
    pl_l = pathloss_los(d2d, cov.fc_ghz, cov.h_bs_m, cov.h_ut_m)
    pl_n = pathloss_nlos(d2d, cov.fc_ghz, cov.h_bs_m, cov.h_ut_m, cov.nlos_model)
    return (p_los * _phi(pmax - pl_l, cov.sigma_los_db)
            + (1.0 - p_los) * _phi(pmax - pl_n, cov.sigma_nlos_db))


def _phi(margin, sigma):
    margin = np.asarray(margin, dtype=np.float64)
    if sigma == 0.0:
        return (margin >= 0).astype(np.float64)
    return ndtr(margin / sigma)


def d_max(snr_req_db: float, cov: CoverageConfig, target: float | None = None,
          tol_m: float = 1e-3) -> float:
    """Largest distance with p_cov(d) >= target, by bisection on [d_min, d_max].

    Returns ``cov.d_max_m`` if the target holds over the whole range; raises if it fails even
    at ``cov.d_min_m``.
    """
    p_star = cov.target if target is None else target
    if not 0.0 < p_star < 1.0:
        raise XhapError(f"coverage target must be in (0, 1), got {p_star!r}")
    lo, hi = cov.d_min_m, cov.d_max_m

    def ok(d):
        return float(coverage_probability(d, snr_req_db, cov)) >= p_star

    if not ok(lo):
        raise XhapError(f"coverage target {p_star:g} not met even at {lo:g} m "
                        f"(SNR_req {snr_req_db:g} dB)")
    if ok(hi):
        return hi
    return bisect_edge(lambda d: not ok(d), lo, hi, tol_m)[0]


def coverage_curve(snr_req_db: float, cov: CoverageConfig, n: int = 400):
    """(distances [n], p_cov [n]) on a log grid from d_min to d_max (about 2 km shown)."""
    d = np.geomspace(cov.d_min_m, min(cov.d_max_m, 2000.0), n)
    return d, coverage_probability(d, snr_req_db, cov)
