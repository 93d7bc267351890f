"""Calibration of the FEC heuristic against the paper's no-restoration minimum SNR."""

from __future__ import annotations

import dataclasses
import math

from scipy.optimize import brentq

from ..config import LinkConfig
from ..errors import XhapError
from .ber import analytic_plr


def analytic_min_snr(link: LinkConfig, target_plr: float = 1e-5, lo: float = -20.0,
                     hi: float = 80.0) -> float:
    """Mean SNR (dB) at which the stationary mean PLR equals ``target_plr`` (ar1 process)."""
    return brentq(lambda m: math.log(analytic_plr(m, link) / target_plr), lo, hi, xtol=1e-4)


def calibrate_fec_gain(link: LinkConfig, target_min_snr_db: float = 30.82,
                       target_plr: float = 1e-5) -> float:
    """The FEC gain G0 (dB) for which ``analytic_min_snr(link) == target_min_snr_db``.

    With the Table III channel, QPSK, R = 0.602 and 256-bit packets this gives G0 ~ 6.93 dB,
    the default of ``FecConfig.gain_db``.
    """

    def f(g0: float) -> float:
        trial = dataclasses.replace(link, fec=dataclasses.replace(link.fec, gain_db=g0))
        return analytic_min_snr(trial, target_plr) - target_min_snr_db

    try:
        return brentq(f, 0.0, 40.0, xtol=1e-4)
    except ValueError:
        raise XhapError(f"no FEC gain in 0..40 dB puts the analytic minimum SNR at "
                        f"{target_min_snr_db:g} dB") from None
