"""Minimum mean SNR for a target (effective) PLR, by bisection with common random numbers.

For one seed the channel draws are made once and reused at every trial mu, so the raw loss
count is non-increasing in mu and the bisection is well defined. Several seeds give the spread
of the answer: at PLR 1e-5 over 1e6 steps only ~10 losses decide it.

Restoration plugs in through ``loss_counter(lost_indices, draws_index) -> int``: the number of
losses left after restoration (default: all of them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..config import LinkConfig, SearchConfig
from ..errors import XhapError
from ..numerics import bisect_edge
from .channel import CHUNK
from .simulate import CAP, candidates, lost_indices

LossCounter = Callable[[np.ndarray, int], int]


def _count_all(lost: np.ndarray, seed_index: int) -> int:
    return int(lost.size)


def min_snr_single(link: LinkConfig, search: SearchConfig, seed: int, seed_index: int = 0,
                   loss_counter: LossCounter | None = None, progress: bool = False,
                   chunk: int = CHUNK, cap: int = CAP) -> float:
    """Smallest mu (within ``search.tol_db``) with effective PLR <= target, for one seed.

    The channel is streamed (:func:`~xhap.link.simulate.candidates`): only the packets that
    can be lost above a floor known to fail are held, so memory stays bounded for any
    ``search.steps``; below the floor ``ok`` is False without counting, and at or above it the
    count is the one on the full draws, so the answer equals the in-memory search's."""
    count = loss_counter or _count_all
    limit = search.target_plr * search.steps

    def fails(d, mu: float) -> bool:
        return count(lost_indices(d, mu, link), seed_index) > limit

    draws, floor = candidates(link, search.steps, seed, f"search{seed_index}", search.lo_db,
                              fails, cap=cap, chunk=chunk, progress=progress)

    def ok(mu: float) -> bool:
        return mu >= floor and not fails(draws, mu)

    lo, hi = search.lo_db, search.hi_db
    if not ok(hi):
        raise XhapError(f"target PLR {search.target_plr:g} not reached even at "
                        f"{hi:g} dB mean SNR (raise search.hi_db)")
    if ok(lo):
        return lo
    return bisect_edge(ok, lo, hi, search.tol_db)[1]


@dataclass
class MinSnrResult:
    min_snr_db: float
    spread_db: float
    per_seed_db: list[float] = field(default_factory=list)
    target_plr: float = 1e-5
    steps: int = 0

    @property
    def seeds(self) -> int:
        return len(self.per_seed_db)

    def to_dict(self) -> dict:
        return {"min_snr_db": self.min_snr_db, "seeds": self.seeds, "spread_db": self.spread_db,
                "per_seed_db": self.per_seed_db, "target_plr": self.target_plr,
                "steps": self.steps}


def min_snr(link: LinkConfig, search: SearchConfig, seed: int,
            loss_counter: LossCounter | None = None, progress: bool = False) -> MinSnrResult:
    """Minimum SNR over ``search.seeds`` independent channel realisations.

    ``min_snr_db`` is the mean over seeds and ``spread_db`` their sample standard deviation
    (0 for a single seed).
    """
    vals = [min_snr_single(link, search, seed, i, loss_counter, progress)
            for i in range(search.seeds)]
    arr = np.asarray(vals)
    spread = float(arr.std(ddof=1)) if arr.size > 1 else 0.0
    return MinSnrResult(min_snr_db=float(arr.mean()), spread_db=spread,
                        per_seed_db=[float(v) for v in vals], target_plr=search.target_plr,
                        steps=search.steps)
