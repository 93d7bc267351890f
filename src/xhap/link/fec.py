"""Heuristic forward-error-correction gain G_FEC(R, SNR) in dB (paper Sec. III-B).

The paper gives no formula, only its shape: the gain decreases with the code rate and saturates at
very low and very high SNR. We use the smallest model with that shape::

    G_FEC(R, s) = G0 * (1 - R) * clip((s - s_lo) / (s_hi - s_lo), 0, 1)

* ``(1 - R)``: an uncoded link (R = 1) gains nothing; more redundancy gains more.
* the ramp: below ``s_lo`` the decoder is past its threshold and gives nothing (flat at 0);
  above ``s_hi`` the gain is the asymptotic coding gain (flat at G0 (1 - R)); in between it
  grows linearly (the waterfall region).

The effective SNR ``s + G_FEC(R, s)`` is non-decreasing in ``s`` (the ramp's slope is >= 0), so
PER stays monotone in SNR, which the minimum-SNR bisection relies on.
G0 is calibrated (docs/link-model.md) so that the no-restoration minimum SNR for PLR <= 1e-5 with
QPSK, R = 0.602, 256-bit packets and the Table III channel matches the paper's 30.82 dB.
"""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np

from ..config import FecConfig, LinkConfig
from ..registry import Registry
from .modulation import ber, per, snr_to_gamma_b


class Fec(Protocol):
    """A FEC model: ``per(snr_db, link)``, the loss probability of one packet at its
    post-combining SNR (dB, a float64 array of any shape), non-increasing in the SNR (the
    minimum-SNR bisection relies on it). A new model is one class with
    ``@FECS.register("name")`` in its own file and one import line in ``xhap/link/__init__.py``.
    """

    name: ClassVar[str]

    def per(self, snr_db: np.ndarray, link: LinkConfig) -> np.ndarray: ...


FECS: Registry = Registry("FEC model", "link.fec.model", "xhap.fec_models")


def fec_for(link: LinkConfig) -> Fec:
    return FECS.get(link.fec.model)()


def fec_gain_db(code_rate: float, snr_db, fec: FecConfig | None = None):
    """G_FEC in dB for code rate ``R`` in (0, 1] at instantaneous SNR ``snr_db`` (any shape)."""
    fec = fec or FecConfig()
    s = np.asarray(snr_db, dtype=np.float64)
    ramp = np.clip((s - fec.snr_lo_db) / (fec.snr_hi_db - fec.snr_lo_db), 0.0, 1.0)
    return fec.gain_db * (1.0 - float(code_rate)) * ramp


@FECS.register("heuristic")
class HeuristicFec:
    """The paper's shape (above) on top of the uncoded BER -> PER of :mod:`.modulation`."""

    def per(self, snr_db, link):
        eff = snr_db + fec_gain_db(link.code_rate, snr_db, link.fec)
        gb = snr_to_gamma_b(eff, link.mcs, link.snr_definition)
        return per(ber(gb, link.mcs), link.packet_bits)
