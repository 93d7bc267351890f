"""The minimum-SNR search without a raw-loss floor: the restoring search equals a naive
in-memory bisection with the plain reference loop (and reaches below where the old 2 % floor
stopped), and the restorer's early-exit count is exact up to the limit and above it otherwise."""

import dataclasses

import numpy as np
import pytest

from xhap.config import LinkConfig, SearchConfig
from xhap.estimators.classical import LinearExtrapolation, ZeroOrderHold
from xhap.link.channel import draw_channel
from xhap.link.search import at_lo_bound, min_snr, min_snr_single
from xhap.link.simulate import lost_indices
from xhap.restoration import Stream, StreamRestorer, restore_loop

L = 8


def _force(n, seed, jump_rate=0.003, noise=0.0):
    """Smooth 3-axis force with occasional steps (which no extrapolation restores)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    f = np.stack([0.6 * np.sin(2 * np.pi * t / 1500), 0.4 * np.cos(2 * np.pi * t / 900),
                  0.2 * np.sin(2 * np.pi * t / 400 + 1)], 1)
    f[:, 0] += np.cumsum((rng.random(n) < jump_rate) * rng.normal(0, 0.3, n))
    return f + noise * rng.normal(size=f.shape)


def _segments(lengths, seed, **kw):
    return [(_force(n, seed + i, **kw), np.zeros((n, 6))) for i, n in enumerate(lengths)]


def reference_unrestored(segments, lost_steps, steps, est, T, mode):
    """Losses left by Algorithm 2 sample by sample (restore_loop): the run cycles through the
    segments, every pass through a segment a stream of its own with an empty buffer."""
    mask = np.zeros(steps, bool)
    mask[np.asarray(lost_steps, np.int64)] = True
    left, t = 0, 0
    while t < steps:
        for f, o in segments:
            n = min(len(f), steps - t)
            if n <= 0:
                break
            r = restore_loop(f[:n], o[:n], mask[t:t + n], est, L, T, mode)
            left += r.lost - r.restored
            t += n
    return left


def naive_min_snr(link, search, seed, seed_index, unrestored):
    """Draw the channel once, in memory; bisect on the count of unrestored losses."""
    d = draw_channel(link, search.steps, seed, stream=f"search{seed_index}")
    limit = search.target_plr * search.steps

    def ok(mu):
        return unrestored(lost_indices(d, mu, link)) <= limit

    lo, hi = search.lo_db, search.hi_db
    assert ok(hi)
    if ok(lo):
        return lo
    while hi - lo > search.tol_db:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize("est,mode", [(ZeroOrderHold(), "paper"),
                                      (LinearExtrapolation(), "deployable")])
@pytest.mark.slow
def test_restoring_search_equals_a_naive_bisection_below_the_old_floor(est, mode):
    steps, T = 20_000, 0.05
    segs = _segments([7_000, 5_000], seed=3)          # 20,000 steps: two passes and a bit
    link = LinkConfig()
    search = SearchConfig(target_plr=1e-3, steps=steps, seeds=1, lo_db=0.0, hi_db=60.0,
                          tol_db=0.1)
    r = StreamRestorer(est, Stream(segs), L)
    got = min_snr_single(link, search, 5, 0, r.loss_counter(T, mode))
    want = naive_min_snr(link, search, 5, 0,
                         lambda lost: reference_unrestored(segs, lost, steps, est, T, mode))
    assert got == want
    assert not at_lo_bound(got, search)
    # where the search used to stop: the SNR at which the raw PLR falls to 2 %
    old_floor = min_snr_single(link, dataclasses.replace(search, target_plr=0.02), 5, 0)
    assert got < old_floor - 1.0
    d = draw_channel(link, steps, 5, stream="search0")
    assert lost_indices(d, got, link).size > 0.02 * steps       # a raw PLR above the floor's
    # the lowest trial SNRs stopped early: far fewer one-step predictions than losses there
    assert r.cache.computed < lost_indices(d, search.lo_db, link).size / 4


def test_target_met_at_lo_db_is_flagged_as_a_bound():
    link, steps = LinkConfig(), 20_000
    search = SearchConfig(target_plr=1e-3, steps=steps, seeds=2, lo_db=26.0, hi_db=60.0)
    res = min_snr(link, search, 5)           # the baseline meets 1e-3 below 26 dB here
    assert res.per_seed_db == [26.0, 26.0] and res.per_seed_at_lo_bound == [True, True]
    out = res.to_dict()
    assert out["at_lo_bound"] and "lower search.lo_db" in out["bound"]
    free = min_snr(link, dataclasses.replace(search, lo_db=0.0), 5).to_dict()
    assert not free["at_lo_bound"] and "bound" not in free


class Counting:
    """Wraps an estimator and counts the windows it is asked to predict."""

    def __init__(self, est):
        self.est, self.rows, self.calls = est, 0, 0
        self.name = est.name

    def predict(self, force, operator):
        self.rows += len(force)
        self.calls += 1
        return self.est.predict(force, operator)


def _patterns(n, rng):
    """Loss masks over n steps: Bernoulli at several rates, bursts, one long chain, ~100 %."""
    out = {}
    for p in (0.01, 0.1, 0.4):
        out[f"bernoulli{p}"] = rng.random(n) < p
    onset = rng.random(n) < 0.02
    burst = np.zeros(n, bool)
    for d in range(12):
        burst[d:] |= onset[:n - d]
    out["bursts"] = burst
    chain = np.zeros(n, bool)
    chain[200:n - 100] = True
    chain[200:n - 100:5] = False               # every 5th received: gaps <= L, one chain
    out["long_chain"] = chain
    out["near_all"] = rng.random(n) < 0.999
    out["all"] = np.ones(n, bool)
    return out


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::RuntimeWarning")     # linear extrapolation of its own
def test_early_exit_count_is_exact_up_to_the_limit_and_above_it_otherwise():  # pushes diverges
    steps = 6_000                  # past both segments: the run cycles back to the first
    segs = _segments([3_000, 2_500], seed=11, jump_rate=0.01, noise=0.01)
    stream = Stream(segs)
    rng = np.random.default_rng(4)
    T = 0.05
    for est in (ZeroOrderHold(), LinearExtrapolation()):
        # one restorer for every pattern, mode, threshold and limit: the one-step cache and
        # the chain memo are shared by all of them, as in a search (common random numbers)
        r = StreamRestorer(est, stream, L)
        r.first_block = 64                      # several blocks even on small runs
        for name, mask in _patterns(steps, rng).items():
            lost = np.flatnonzero(mask)
            for mode in ("paper", "deployable"):
                full = reference_unrestored(segs, lost, steps, est, T, mode)
                assert r.unrestored(lost, T, mode) == full, (name, mode)
                k, restored = r.count(lost, [0.02, T, 0.2], mode)
                assert restored[1] == lost.size - full, (name, mode)
                assert restored[0] == lost.size - reference_unrestored(
                    segs, lost, steps, est, 0.02, mode), (name, mode)
                for limit in {0, 1, 3, 10, 40, max(full - 1, 0), full, full + 1, 10**9}:
                    got = r.unrestored(lost, T, mode, limit)
                    if full <= limit:
                        assert got == full, (name, mode, limit)
                    else:
                        assert limit < got <= full, (name, mode, limit, got, full)
                fresh = StreamRestorer(est, stream, L, use_cache=False)
                fresh.first_block = 64
                assert (fresh.unrestored(lost, T, mode, 5)
                        == r.unrestored(lost, T, mode, 5)), (name, mode)


def test_early_exit_stops_after_a_few_levels_and_blocks():
    """Near 100 % loss nothing is estimated (the buffer never fills); one long chain stops
    after a few rank levels; at a moderate raw PLR the first block decides."""
    n = 100_000
    f = _force(n, 2, jump_rate=0.01, noise=0.05)           # noisy: losses fail often at 0.01
    stream = Stream([(f, np.zeros((n, 6)))])
    est = Counting(ZeroOrderHold())
    r = StreamRestorer(est, stream, L)
    assert r.unrestored(np.arange(n), 0.01, "paper", 10) > 10 and est.rows == 0
    chain = np.arange(50, n)
    chain = chain[chain % 5 != 0]                          # 80,000 losses, one chain
    got = r.unrestored(chain, 0.01, "paper", 10)
    assert got > 10 and est.calls < 40 and est.rows < 40
    lost = np.flatnonzero(np.random.default_rng(0).random(n) < 0.1)
    est.rows = est.calls = 0
    assert r.unrestored(lost, 0.01, "paper", 10) > 10
    assert est.rows <= r.first_block < lost.size / 2
    # the full count agrees with the engine without a limit, and is far above the limit
    full = StreamRestorer(ZeroOrderHold(), stream, L).unrestored(lost, 0.01, "paper")
    assert full > 100
