"""Packet losses over a horizon: Bernoulli outcomes of PER_t (paper Eqs. 5-6)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..config import LinkConfig
from ..numerics import bisect_edge
from .ber import per_from_snr_db
from .channel import ChannelDraws, draw_channel

# Packets whose PER is below this are not evaluated: with uniforms on a 2^-53 grid such a packet
# could only be lost if its uniform were exactly 0 (probability 2^-53 per packet).
NEGLIGIBLE_PER = 1e-17


@lru_cache(maxsize=256)
def per_cutoff_db(link: LinkConfig) -> float:
    """Smallest SNR (dB) above which PER < NEGLIGIBLE_PER; PER is non-increasing in SNR."""
    lo, hi = -100.0, 200.0
    if per_from_snr_db(hi, link) >= NEGLIGIBLE_PER:
        return float("inf")
    return bisect_edge(lambda mu: per_from_snr_db(mu, link) < NEGLIGIBLE_PER, lo, hi,
                       max_iter=80)[1]


def lost_indices(draws: ChannelDraws, mu_db: float, link: LinkConfig) -> np.ndarray:
    """Sorted indices of the packets lost at mean SNR ``mu_db`` (int64 array)."""
    snr = draws.snr_db(mu_db)
    cand = np.flatnonzero(snr < per_cutoff_db(link))
    if cand.size == 0:
        return cand
    p = per_from_snr_db(snr[cand], link)
    return cand[draws.uniform[cand] < p]


def loss_mask(draws: ChannelDraws, mu_db: float, link: LinkConfig) -> np.ndarray:
    """[n] bool, True where the packet is lost."""
    mask = np.zeros(draws.n, dtype=bool)
    mask[lost_indices(draws, mu_db, link)] = True
    return mask


@dataclass
class LinkResult:
    plr: float
    lost: int
    steps: int
    snr_db: float

    def to_dict(self) -> dict:
        return {"plr": self.plr, "lost": self.lost, "steps": self.steps, "snr_db": self.snr_db}


def simulate_plr(link: LinkConfig, snr_db: float, steps: int, seed: int,
                 stream: str | int = "plr") -> LinkResult:
    """Simulate ``steps`` packets at mean SNR ``snr_db``; PLR = lost / steps (Eq. 6)."""
    draws = draw_channel(link, steps, seed, stream)
    lost = int(lost_indices(draws, snr_db, link).size)
    return LinkResult(plr=lost / steps, lost=lost, steps=steps, snr_db=float(snr_db))
