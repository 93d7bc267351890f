"""Bit and packet error rates and the analytic mean PLR (paper Eqs. 4-10).

All functions are vectorised over numpy arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.special import erfc

from ..config import MCS_BITS, LinkConfig
from .fec import fec_gain_db


def ber(gamma_b, mcs: str):
    """Bit error rate at linear per-bit SNR ``gamma_b`` (Eb/N0), paper Eq. 4.

    BPSK/QPSK: ``0.5 erfc(sqrt(g))``; 16QAM: ``0.375 erfc(sqrt(0.4 g))`` (Gray-coded, nearest
    neighbour approximation). Both forms take Eb/N0; see :func:`per_from_snr_db` for the
    conversion from a channel SNR.
    """
    g = np.maximum(np.asarray(gamma_b, dtype=np.float64), 0.0)
    if mcs in ("bpsk", "qpsk"):
        return 0.5 * erfc(np.sqrt(g))
    if mcs == "16qam":
        return 0.375 * erfc(np.sqrt(0.4 * g))
    raise ValueError(f"unknown MCS {mcs!r}")


def per(bit_error_rate, packet_bits: int):
    """PER = 1 - (1 - BER)^N_b, computed as -expm1(N_b log1p(-BER)) so tiny BERs do not round
    to 0 (at BER = 1e-12 and N_b = 256 the naive form loses all digits)."""
    b = np.clip(np.asarray(bit_error_rate, dtype=np.float64), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        return -np.expm1(packet_bits * np.log1p(-b))


def snr_to_gamma_b(snr_eff_db, mcs: str, snr_definition: str = "es_n0"):
    """Linear per-bit SNR from an effective SNR in dB.

    ``es_n0`` (default): the SNR is the channel's symbol SNR Es/N0, so Eb/N0 = Es/N0 / b(M)
    (the coding gain is carried by G_FEC). ``eb_n0``: the paper's literal reading, the SNR is
    put into the BER forms as it is.
    """
    g = np.power(10.0, np.asarray(snr_eff_db, dtype=np.float64) / 10.0)
    if snr_definition == "es_n0":
        return g / MCS_BITS[mcs]
    if snr_definition == "eb_n0":
        return g
    raise ValueError(f"unknown snr_definition {snr_definition!r}")


def per_from_snr_db(snr_db, link: LinkConfig):
    """PER of one packet whose post-combining instantaneous SNR is ``snr_db``:
    SNR -> SNR + G_FEC(R, SNR) -> Eb/N0 -> BER -> PER (``fec.model = "heuristic"``), or the
    5G NR LDPC block error rate of the shipped table (``"nr-ldpc"``, Es/N0)."""
    s = np.asarray(snr_db, dtype=np.float64)
    if link.fec.model == "nr-ldpc":
        from .nr_ldpc import loss_probability, table_for

        if link.snr_definition == "eb_n0":       # the table is in Es/N0 = Eb/N0 * b R
            s = s + 10.0 * np.log10(link.spectral_efficiency)
        return loss_probability(table_for(link.mcs, link.code_rate, link.packet_bits), s)
    eff = s + fec_gain_db(link.code_rate, s, link.fec)
    gb = snr_to_gamma_b(eff, link.mcs, link.snr_definition)
    return per(ber(gb, link.mcs), link.packet_bits)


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
