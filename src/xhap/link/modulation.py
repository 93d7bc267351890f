"""Uncoded bit and packet error rates (paper Eqs. 4-5) and the SNR -> Eb/N0 conversion; the
building blocks of the heuristic FEC model. Vectorised over numpy arrays."""

from __future__ import annotations

import numpy as np

from ..config import MCS_BITS


def ber(gamma_b, mcs: str):
    """Bit error rate at linear per-bit SNR ``gamma_b`` (Eb/N0), paper Eq. 4.

    BPSK/QPSK: ``0.5 erfc(sqrt(g))``; 16QAM: ``0.375 erfc(sqrt(0.4 g))`` (Gray-coded, nearest
    neighbour approximation). Both forms take Eb/N0; see :func:`per_from_snr_db` for the
    conversion from a channel SNR.
    """
    from scipy.special import erfc  # scipy is slow to import: only when a BER is computed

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
