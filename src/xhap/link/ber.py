"""Packet error rate of the configured FEC model and the analytic mean PLR (paper Eqs. 4-10).

All functions are vectorised over numpy arrays.
"""

from __future__ import annotations

import numpy as np

from ..config import LinkConfig
from .fec import fec_for
from .modulation import ber, per, snr_to_gamma_b  # noqa: F401  (their home before the split)


def per_from_snr_db(snr_db, link: LinkConfig):
    """PER of one packet whose post-combining instantaneous SNR is ``snr_db``, from the
    configured FEC model (``link.fec.model``, a registered :class:`~xhap.link.fec.Fec`):
    ``heuristic`` SNR -> SNR + G_FEC(R, SNR) -> Eb/N0 -> BER -> PER, or ``nr-ldpc`` the 5G NR
    LDPC block error rate of the shipped table (Es/N0)."""
    return fec_for(link).per(np.asarray(snr_db, dtype=np.float64), link)


def analytic_plr(mu_db: float, link: LinkConfig, n_shadow: int = 96, n_fade: int = 4000):
    """E[PER_t] for the default ``ar1`` process: the stationary mean PLR, by quadrature.

    SNR_t = mu + S + 10 log10(G), S ~ N(0, sigma_sh^2), G = mean of L i.i.d. Exp(1) branch gains
    (a Gamma(L, 1/L) variable; G = 1 without fading). Gauss-Hermite over S, and over log G a
    trapezoid rule on a fine grid (the loss tail lives in deep fades, G << 1). This is the
    independent reference that simulated PLRs are tested against.
    """
    from scipy.special import gammaln

    x, w = np.polynomial.hermite_e.hermegauss(n_shadow)
    w = w / np.sqrt(2 * np.pi)
    s = link.sigma_sh_db * x
    if link.fading == "none":
        return float(np.sum(w * per_from_snr_db(mu_db + s, link)))
    L = link.l_div
    lg = np.linspace(np.log(1e-12), np.log(60.0), n_fade)
    g = np.exp(lg)
    # density of G = Gamma(L, scale 1/L) with respect to log g: f(g) * g
    logpdf = L * np.log(L) + L * np.log(g) - L * g - gammaln(L)
    dens = np.exp(logpdf)
    fade_db = 10 * np.log10(g)
    p = per_from_snr_db(mu_db + s[:, None] + fade_db[None, :], link)
    inner = np.trapezoid(p * dens[None, :], lg, axis=1)
    return float(np.sum(w * inner))
