"""Batched restoration engine, equal to :func:`restore_loop` (property-tested).

Within a stream, a lost sample i depends on earlier losses only through the buffer, i.e. on
losses j with i - L <= j < i. Sorting the losses and cutting them into chains (a new chain where
the gap to the previous loss exceeds L), the k-th loss of a chain depends only on losses of
lower rank in the same chain. So all losses of the same rank are estimated in one batched call:
rank 0 (an isolated loss, the buffer holds only received forces) reads the one-step prediction
of its position from :class:`OneStepCache` (filled lazily, kept across SNRs, thresholds and
seeds); higher ranks build their windows from the received forces and the values pushed for the
earlier losses of their chain, and are memoised by chain prefix.
"""

from __future__ import annotations

import numpy as np

from .algorithm import MODES
from .stream import Stream

MEMO_LIMIT = 300_000   # chained-loss estimates kept per restorer before the memo is cleared


class OneStepCache:
    """One-step predictions (true history) over the concatenated stream, computed lazily for
    the positions asked for and kept: across the iterations of an SNR search, thresholds and
    experiments the same isolated losses are looked up again, not recomputed."""

    def __init__(self, estimator, stream: Stream, L: int):
        self.estimator, self.stream, self.L = estimator, stream, L
        self._pred = np.zeros((stream.total, 3), np.float32)
        self._have = np.zeros(stream.total, bool)
        self.computed = 0

    def get(self, i: np.ndarray) -> np.ndarray:
        """Predictions at global positions ``i`` (each at least L into its segment)."""
        need = i[~self._have[i]]
        if need.size:
            need = np.unique(need)
            f, o = self.stream.force, self.stream.operator
            offs = np.arange(-self.L, 0)
            for a in range(0, need.size, 65536):
                j = need[a:a + 65536]
                self._pred[j] = self.estimator.predict(f[j[:, None] + offs],
                                                       o[j[:, None] + offs + 1])
            self._have[need] = True
            self.computed += need.size
        return self._pred[i]

    def segment(self, s: int, k: np.ndarray) -> np.ndarray:
        return self.get(self.stream.starts[s] + np.asarray(k))


def _first_fill(lost_local: np.ndarray, n_steps: int, L: int) -> int:
    """Index of the first received sample at or after L-1 (the buffer is filled after it)."""
    k = lost_local[lost_local >= L - 1]
    # the losses from L-1 on form a run L-1, L, ..., L-1+r-1 of length r: the first success
    # is at L-1+r (or never, within n_steps)
    run = int(np.sum(k == (L - 1) + np.arange(k.size))) if k.size else 0
    return min(L - 1 + run, n_steps)


def _restore(force, operator, pos, chain_start, early, L, thresholds, mode, estimator,
             cache=None, want_pushed=False, memo: dict | None = None):
    """Core of the engine over many independent streams at once.

    pos [K]: positions of the losses in ``force``/``operator`` (sorted within each stream);
    chain_start [K]: a loss that starts a chain (first of its stream, or gap > L);
    early [K]: losses before the buffer filled (they push zero).
    Returns restored [len(thresholds)] (and the pushed values per threshold).

    ``memo`` keeps the estimates of chained losses keyed by (mode, threshold, the positions of
    the chain up to the loss): the whole chain prefix fixes the window, so a chain that an SNR
    search meets again (common random numbers) costs no model call.
    """
    K = pos.size
    ar = np.arange(K)
    first = np.maximum.accumulate(np.where(chain_start, ar, 0))
    rank = ar - first
    order = np.argsort(rank, kind="stable")
    rs = rank[order]
    cuts = np.flatnonzero(np.diff(rs)) + 1
    levels = [order[a:b] for a, b in zip(np.concatenate([[0], cuts]),
                                         np.concatenate([cuts, [K]]))]
    levels = [(int(rank[lv[0]]), lv[~early[lv]]) for lv in levels]
    offs = np.arange(-L, 0)

    def run(threshold):
        pushed = np.zeros((K, 3), dtype=np.float32)
        err = np.full(K, np.inf)
        for p, sel in levels:
            if sel.size == 0:
                continue
            i = pos[sel]
            if p == 0 and cache is not None:
                est = cache(i)
            elif memo is not None:
                tag = (mode, threshold)
                keys = [(tag, tuple(pos[first[k]:k + 1].tolist())) for k in sel.tolist()]
                hit = np.array([kk in memo for kk in keys], dtype=bool)
                est = np.empty((sel.size, 3), np.float32)
                if hit.any():
                    est[hit] = [memo[kk] for kk, h in zip(keys, hit) if h]
                miss = np.flatnonzero(~hit)
                if miss.size:
                    est[miss] = _predict_chained(force, operator, pos, sel[miss], p, L, offs,
                                                 pushed, estimator)
                    for m in miss.tolist():
                        memo[keys[m]] = est[m]
            else:
                est = _predict_chained(force, operator, pos, sel, p, L, offs, pushed, estimator)
            e = np.abs(est.astype(np.float64) - force[i]).mean(axis=1)
            err[sel] = e
            keep = np.ones(sel.size, bool) if threshold is None else e <= threshold
            pushed[sel] = np.where(keep[:, None], est, 0.0)
        return pushed, err

    restored = np.zeros(thresholds.size, dtype=np.int64)
    all_pushed = []
    if mode == "deployable":
        pushed, err = run(None)
        restored[:] = [(err <= T).sum() for T in thresholds]
        all_pushed = [pushed] * thresholds.size
    else:
        for t, T in enumerate(thresholds):
            pushed, err = run(float(T))
            restored[t] = int((err <= T).sum())
            all_pushed.append(pushed)
    return (restored, all_pushed) if want_pushed else restored


def _predict_chained(force, operator, pos, sel, p, L, offs, pushed, estimator):
    """Estimates for the rank-p losses ``sel``: true windows with the chain's pushes put in."""
    i = pos[sel]
    win = force[i[:, None] + offs].astype(np.float32)
    for d in range(1, min(p, L) + 1):
        k2 = sel - d
        j = pos[k2]
        rows = np.flatnonzero(i - j <= L)
        win[rows, L - (i[rows] - j[rows])] = pushed[k2[rows]]
    ops = operator[i[:, None] + offs + 1].astype(np.float32)
    return np.asarray(estimator.predict(win, ops), dtype=np.float32)


def restore_batched(force, operator, lost_idx, n_steps: int, estimator, L: int, thresholds,
                    mode: str = "paper", cache=None, return_stream: bool = False):
    """Restore the losses ``lost_idx`` (sorted local indices < n_steps) of one stream.

    Returns (lost, restored [len(thresholds)]) and, with ``return_stream``, the rendered force
    stream of each threshold ([len(thresholds), n_steps, 3]). ``cache(i)`` may return the
    one-step predictions at positions i (rank-0 losses then need no model call).
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}")
    thresholds = np.atleast_1d(np.asarray(thresholds, dtype=np.float64))
    idx = np.asarray(lost_idx, dtype=np.int64)
    force = np.asarray(force)
    K = idx.size
    streams = None
    if return_stream:
        streams = np.repeat(force[None, :n_steps].astype(np.float64), thresholds.size, axis=0)
    if K == 0:
        restored = np.zeros(thresholds.size, dtype=np.int64)
        return (0, restored, streams) if return_stream else (0, restored)
    early = idx < _first_fill(idx, n_steps, L)
    chain_start = np.concatenate([[True], np.diff(idx) > L])
    restored, pushed = _restore(force, operator, idx, chain_start, early, L, thresholds, mode,
                                estimator, cache, want_pushed=True)
    if return_stream:
        for t in range(thresholds.size):
            streams[t, idx] = pushed[t]
        return K, restored, streams
    return K, restored


class StreamRestorer:
    """Restoration over a long run of steps on a :class:`Stream`, with a shared cache."""

    def __init__(self, estimator, stream: Stream, L: int, use_cache: bool = True):
        from ..estimators.spec import require_window

        self.estimator, self.stream, self.L = estimator, stream, require_window(estimator, L)
        self.cache = OneStepCache(estimator, stream, L) if use_cache else None
        self.memo: dict | None = {} if use_cache else None

    def count(self, lost_steps: np.ndarray, thresholds, mode: str = "paper"):
        """(lost, restored [len(thresholds)]) over the lost steps of a run: every (pass,
        segment) is its own stream, and all of them go through one engine call, so each
        chain rank costs one model call for the whole run."""
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}")
        thresholds = np.atleast_1d(np.asarray(thresholds, dtype=np.float64))
        groups = self.stream.split(lost_steps)
        if not groups:
            return 0, np.zeros(thresholds.size, dtype=np.int64)
        pos, start, early = [], [], []
        for (_q, s), k in groups.items():
            n = int(self.stream.lengths[s])
            pos.append(self.stream.starts[s] + k)
            cs = np.concatenate([[True], np.diff(k) > self.L])
            start.append(cs)
            early.append(k < _first_fill(k, n, self.L))
        pos = np.concatenate(pos)
        cache = self.cache.get if self.cache is not None else None
        if self.memo is not None and len(self.memo) > MEMO_LIMIT:
            self.memo.clear()
        restored = _restore(self.stream.force, self.stream.operator, pos,
                            np.concatenate(start), np.concatenate(early), self.L, thresholds,
                            mode, self.estimator, cache, memo=self.memo)
        return int(pos.size), restored

    def loss_counter(self, threshold: float, mode: str = "paper", steps: int | None = None,
                     max_raw_plr: float = 0.02):
        """A ``loss_counter`` for :func:`xhap.link.min_snr`: losses left after restoration.

        Above ``max_raw_plr`` raw losses the point counts as failing without restoring (at
        2 % it would take 99.95 % restored to reach 1e-5; it keeps the bisection fast).
        """

        def count(lost: np.ndarray, seed_index: int) -> int:
            if steps is not None and lost.size > max_raw_plr * steps:
                return int(lost.size)
            k, r = self.count(lost, [threshold], mode)
            return int(k - r[0])

        return count
