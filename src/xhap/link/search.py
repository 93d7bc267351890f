"""Minimum mean SNR for a target (effective) PLR, by bisection with common random numbers.

For one seed the channel draws are made once and reused at every trial mu, so the raw loss
count is non-increasing in mu and the bisection is well defined. Several seeds give the spread
of the answer: at PLR 1e-5 over 1e6 steps only ~10 losses decide it.

Restoration plugs in through ``loss_counter(lost_indices, draws_index, limit) -> int``: the
number of losses left after restoration (default: all of them). A trial SNR fails when that
number exceeds ``limit = target_plr * steps``, so the counter may stop early: it must return the
exact count when the count is <= ``limit`` and any number > ``limit`` otherwise (the restorer's
counter, :meth:`xhap.restoration.StreamRestorer.unrestored`, returns a lower bound then). The
decisions, and so the answer, are those of a full count at any raw PLR.

Only the configured lower end stops the search: where the target is already met at
``search.lo_db`` the answer is ``lo_db`` itself, an upper bound on the minimum SNR
(:func:`at_lo_bound`, :data:`LO_BOUND_REASON`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..config import LinkConfig, SearchConfig
from ..errors import XhapError
from ..numerics import bisect_edge
from .channel import CHUNK, ChannelDraws, segments, stream_channel
from .simulate import lost_indices, lost_positions

CAP = 1 << 21        # candidates a streamed search holds before it raises its floor (~40 MB)

class RawFails:
    """``fails(draws, mu)`` for the raw loss count: more than ``limit`` packets lost (a
    picklable stand-in for a closure, so that a worker can use it)."""

    def __init__(self, link: LinkConfig, limit: float):
        self.link, self.limit = link, limit

    def __call__(self, draws: ChannelDraws, mu: float) -> bool:
        return int(lost_indices(draws, mu, self.link).size) > self.limit


def candidates(link: LinkConfig, steps: int, seed: int, stream: str | int, mu_floor: float,
               fails, cap: int = CAP, chunk: int = CHUNK, progress: bool = False,
               begin: int = 0, mu_ceiling: float = 150.0) -> tuple[ChannelDraws, float]:
    """The draws of the packets lost at the returned floor (with common random numbers, every
    packet lost at some mean SNR >= the floor is among them), from a streamed channel: (a
    subset of the draws with their steps in ``index``, floor).

    Starts at ``mu_floor``; whenever more than ``cap`` candidates are held, the floor rises
    to the largest SNR at which the steps drawn so far already fail (``fails(draws, mu)``:
    True when the losses at ``mu`` among ``draws`` exceed the target over *all* ``steps``),
    which is safe for a count that only grows with more losses: the answer of the search is
    above it, and packets not lost at it can be dropped. At or above the floor,
    ``lost_indices`` on the subset equals that on the full draws. ``begin``: the first
    step (a segment boundary; a worker's share of a run, see :func:`merge_candidates`).
    ``mu_ceiling``: the search's upper end; steps that already fail there end the search
    with one error line (the target cannot be met).
    """
    held: list[ChannelDraws] = []
    size, floor, check_at = 0, float(mu_floor), cap
    for start, d in stream_channel(link, steps, seed, stream, chunk=chunk, progress=progress,
                                   begin=begin):
        keep = lost_positions(d, floor, link)
        held.append(d.take(keep, start))
        size += keep.size
        if size > check_at:
            so_far = ChannelDraws.concat(held)
            lo, hi = floor, max(floor, mu_ceiling)
            if fails(so_far, lo):
                if fails(so_far, hi):
                    raise XhapError(f"the target PLR is not reached even at {hi:g} dB mean "
                                    f"SNR (raise search.hi_db)")
                floor = bisect_edge(lambda mu, d=so_far: not fails(d, mu), lo, hi, 1e-3)[0]
                so_far = so_far.take(lost_positions(so_far, floor, link))
            held, size = [so_far], so_far.n
            # a prefix that does not fail yet: look again only once it has doubled (a target
            # this loose holds many candidates; checking every chunk would be quadratic)
            check_at = max(cap, 2 * size)
    return ChannelDraws.concat(held) if len(held) > 1 else held[0], floor


def merge_candidates(parts: list[tuple[ChannelDraws, float]],
                     link: LinkConfig) -> tuple[ChannelDraws, float]:
    """The candidates of a whole run from those of its pieces (each from :func:`candidates`
    on its own steps, its floor raised on its own losses). Each piece holds every packet
    lossable at or above its floor, and a floor one piece already fails the whole run fails
    too (a count that only grows with more losses), so the highest floor is safe and every
    piece's packets lost at it are all the run's (and a packet lost at some mu is lost at
    every lower one)."""
    floor = max(f for _, f in parts)
    kept = [d.take(lost_positions(d, floor, link)) for d, _ in parts]
    return ChannelDraws.concat(kept), floor


# loss_counter(lost steps, seed index, limit) -> losses left after restoration: exact when
# <= limit, any number > limit otherwise (see the module docstring)
LossCounter = Callable[[np.ndarray, int, float], int]

LO_BOUND_REASON = ("search.lo_db reached: the target is met at the lower end of the search; "
                   "lower search.lo_db")


def at_lo_bound(value_db: float, search: SearchConfig) -> bool:
    """Whether a minimum SNR of :func:`min_snr_single` is the search's lower end (the target
    is met at ``search.lo_db``): then it is an upper bound, not a measurement. A bisected
    value is always above ``lo_db``."""
    return bool(value_db <= search.lo_db)


def min_snr_single(link: LinkConfig, search: SearchConfig, seed: int, seed_index: int = 0,
                   loss_counter: LossCounter | None = None, progress: bool = False,
                   chunk: int = CHUNK, cap: int = CAP, executor=None) -> float:
    """Smallest mu (within ``search.tol_db``) with effective PLR <= target, for one seed.

    The channel is streamed (:func:`~xhap.link.simulate.candidates`): only the packets that
    can be lost above a floor known to fail are held, so memory stays bounded for any
    ``search.steps``; below the floor ``ok`` is False without counting, and at or above it the
    count is the one on the full draws, so the answer equals the in-memory search's. A
    parallel ``executor`` collects the candidates of each segment on its workers (raw counts
    only: a restoring ``loss_counter`` runs in one process) with the same answer."""
    if _split(executor, loss_counter):
        return min_snr_parallel(link, search, seed, [seed_index], executor, progress,
                                chunk, cap)[0]
    fails = _fails(link, search, seed_index, loss_counter)
    draws, floor = candidates(link, search.steps, seed, f"search{seed_index}", search.lo_db,
                              fails, cap=cap, chunk=chunk, progress=progress,
                              mu_ceiling=search.hi_db)
    return _bisect(draws, floor, fails, search)


def _split(executor, loss_counter: LossCounter | None) -> bool:
    """Whether a search goes to the executor's workers: raw counts only (a restoring
    counter needs the estimator and the traces in one process)."""
    return loss_counter is None and executor is not None and executor.parallel


def _fails(link: LinkConfig, search: SearchConfig, seed_index: int,
           loss_counter: LossCounter | None):
    limit = search.target_plr * search.steps
    if loss_counter is None:
        return RawFails(link, limit)

    def fails(d, mu: float) -> bool:
        return loss_counter(lost_indices(d, mu, link), seed_index, limit) > limit

    return fails


def _bisect(draws, floor: float, fails, search: SearchConfig) -> float:
    def ok(mu: float) -> bool:
        return mu >= floor and not fails(draws, mu)

    lo, hi = search.lo_db, search.hi_db
    if not ok(hi):
        raise XhapError(f"target PLR {search.target_plr:g} not reached even at "
                        f"{hi:g} dB mean SNR (raise search.hi_db)")
    if ok(lo):
        return lo                   # a bound: at_lo_bound(lo, search)
    return bisect_edge(ok, lo, hi, search.tol_db)[1]


def _candidates_task(link, steps, seed, stream, lo_db, hi_db, limit, cap, chunk, begin):
    return candidates(link, steps, seed, stream, lo_db, RawFails(link, limit), cap=cap,
                      chunk=chunk, begin=begin, mu_ceiling=hi_db)


def min_snr_parallel(link: LinkConfig, search: SearchConfig, seed: int, seed_indices,
                     executor, progress: bool = False, chunk: int = CHUNK,
                     cap: int = CAP) -> list[float]:
    """The raw-count min SNR of each seed index, every (seed, segment) piece one task of
    ``executor``: each piece's candidates above its own floor are merged per seed
    (:func:`~xhap.link.simulate.merge_candidates`), then bisected here."""
    limit = search.target_plr * search.steps
    pieces = segments(0, search.steps, link.segment_steps)
    tasks = [(link, n, seed, f"search{i}", search.lo_db, search.hi_db, limit, cap, chunk, a)
             for i in seed_indices for a, n in pieces]
    parts = executor.starmap(_candidates_task, tasks, "segments" if progress else None)
    out = []
    for j in range(len(seed_indices)):
        mine = parts[j * len(pieces):(j + 1) * len(pieces)]
        draws, floor = merge_candidates(mine, link)
        out.append(_bisect(draws, floor, RawFails(link, limit), search))
    return out


@dataclass
class SearchResult:
    min_snr_db: float
    spread_db: float
    per_seed_db: list[float] = field(default_factory=list)
    target_plr: float = 1e-5
    steps: int = 0
    # per seed: the search stopped at search.lo_db (the value is an upper bound there)
    per_seed_at_lo_bound: list[bool] = field(default_factory=list)

    @property
    def seeds(self) -> int:
        return len(self.per_seed_db)

    @property
    def at_lo_bound(self) -> bool:
        return any(self.per_seed_at_lo_bound)

    def to_dict(self) -> dict:
        out = {"min_snr_db": self.min_snr_db, "seeds": self.seeds, "spread_db": self.spread_db,
               "per_seed_db": self.per_seed_db, "target_plr": self.target_plr,
               "steps": self.steps, "at_lo_bound": self.at_lo_bound}
        if self.at_lo_bound:
            out.update(per_seed_at_lo_bound=self.per_seed_at_lo_bound, bound=LO_BOUND_REASON)
        return out


def min_snr(link: LinkConfig, search: SearchConfig, seed: int,
            loss_counter: LossCounter | None = None, progress: bool = False,
            executor=None) -> SearchResult:
    """Minimum SNR over ``search.seeds`` independent channel realisations.

    ``min_snr_db`` is the mean over seeds and ``spread_db`` their sample standard deviation
    (0 for a single seed); a seed whose search stopped at ``search.lo_db`` is flagged in
    ``per_seed_at_lo_bound`` (the mean is then an upper bound). A parallel ``executor``
    spreads the seeds and the segments of each seed's run over its workers (raw counts; the
    same answer as serially).
    """
    if _split(executor, loss_counter):
        vals = min_snr_parallel(link, search, seed, list(range(search.seeds)), executor,
                                progress)
    else:
        vals = [min_snr_single(link, search, seed, i, loss_counter, progress)
                for i in range(search.seeds)]
    arr = np.asarray(vals)
    spread = float(arr.std(ddof=1)) if arr.size > 1 else 0.0
    return SearchResult(min_snr_db=float(arr.mean()), spread_db=spread,
                        per_seed_db=[float(v) for v in vals], target_plr=search.target_plr,
                        steps=search.steps,
                        per_seed_at_lo_bound=[at_lo_bound(v, search) for v in vals])
