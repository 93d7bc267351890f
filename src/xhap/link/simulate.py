"""Packet losses over a horizon: Bernoulli outcomes of PER_t (paper Eqs. 5-6)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..config import LinkConfig
from ..numerics import bisect_edge
from .ber import per_from_snr_db
from .channel import CHUNK, ChannelDraws, segments, stream_channel

# Packets whose PER is below this are not evaluated: with uniforms on a 2^-53 grid such a packet
# could only be lost if its uniform were exactly 0 (probability 2^-53 per packet).
NEGLIGIBLE_PER = 1e-17


PER_BLOCK = 1 << 18


@lru_cache(maxsize=256)
def per_cutoff_db(link: LinkConfig) -> float:
    """Smallest SNR (dB) above which PER < NEGLIGIBLE_PER; PER is non-increasing in SNR."""
    lo, hi = -100.0, 200.0
    if per_from_snr_db(hi, link) >= NEGLIGIBLE_PER:
        return float("inf")
    return bisect_edge(lambda mu: per_from_snr_db(mu, link) < NEGLIGIBLE_PER, lo, hi,
                       max_iter=80)[1]


def lost_indices(draws: ChannelDraws, mu_db: float, link: LinkConfig) -> np.ndarray:
    """Sorted steps of the packets lost at mean SNR ``mu_db`` (int64 array; the steps of
    ``draws.index`` where the draws are a subset)."""
    cand = lost_positions(draws, mu_db, link)
    return cand if draws.index is None else draws.index[cand]


def lost_positions(draws: ChannelDraws, mu_db: float, link: LinkConfig) -> np.ndarray:
    """Positions in ``draws`` of the packets lost at mean SNR ``mu_db`` (sorted int64)."""
    snr = draws.snr_db(mu_db)
    cand = np.flatnonzero(snr < per_cutoff_db(link))
    if cand.size:
        # PER in blocks: its float64 temporaries stay small however many packets are near
        lost = np.empty(cand.size, bool)
        for i in range(0, cand.size, PER_BLOCK):
            c = cand[i:i + PER_BLOCK]
            lost[i:i + PER_BLOCK] = draws.uniform[c] < per_from_snr_db(snr[c], link)
        cand = cand[lost]
    return cand


@dataclass
class LinkResult:
    plr: float
    lost: int
    steps: int
    snr_db: float

    def to_dict(self) -> dict:
        return {"plr": self.plr, "lost": self.lost, "steps": self.steps, "snr_db": self.snr_db}


def simulate_plr(link: LinkConfig, snr_db: float, steps: int, seed: int,
                 stream: str | int = "plr", chunk: int = CHUNK,
                 progress: bool = False, executor=None) -> LinkResult:
    """Simulate ``steps`` packets at mean SNR ``snr_db``; PLR = lost / steps (Eq. 6).

    Streams the channel in chunks (:func:`~xhap.link.channel.stream_channel`): memory is one
    chunk for any ``steps``, and the answer does not depend on ``chunk``. With a parallel
    ``executor`` (:class:`xhap.executor.Executor`) the segments of the run
    (``link.segment_steps``) are counted on its workers: the same answer, since a segment's
    draws depend only on the seed and its index."""
    pieces = segments(0, steps, link.segment_steps)
    if executor is not None and executor.parallel and len(pieces) > 1:
        tasks = [(link, snr_db, seed, stream, a, n, chunk) for a, n in pieces]
        lost = sum(executor.starmap(lost_in, tasks, "segments" if progress else None))
    else:
        lost = lost_in(link, snr_db, seed, stream, 0, steps, chunk, progress)
    return LinkResult(plr=lost / steps, lost=lost, steps=steps, snr_db=float(snr_db))


def lost_in(link: LinkConfig, snr_db: float, seed: int, stream: str | int, begin: int,
            steps: int, chunk: int = CHUNK, progress: bool = False) -> int:
    """Packets lost at ``snr_db`` among steps ``begin .. begin+steps-1`` (a task)."""
    return sum(int(lost_indices(d, snr_db, link).size) for _, d in
               stream_channel(link, steps, seed, stream, chunk=chunk, progress=progress,
                              begin=begin))


def lost_steps(link: LinkConfig, snr_db: float, steps: int, seed: int, stream: str | int,
               chunk: int = CHUNK) -> np.ndarray:
    """The sorted steps lost at ``snr_db`` over ``steps`` steps, streamed (memory: one chunk
    and the lost steps). Equal to ``lost_indices(draw_channel(...), snr_db, link)``."""
    parts = [start + lost_indices(d, snr_db, link) for start, d in
             stream_channel(link, steps, seed, stream, chunk=chunk)]
    return np.concatenate(parts) if len(parts) > 1 else parts[0]
