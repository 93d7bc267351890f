"""Batched restoration engine, equal to :func:`restore_loop` (property-tested).

Within a stream, a lost sample i depends on earlier losses only through the buffer, i.e. on
losses j with i - L <= j < i. Sorting the losses and cutting them into chains (a new chain where
the gap to the previous loss exceeds L), the k-th loss of a chain depends only on losses of
lower rank in the same chain. So all losses of the same rank are estimated in one batched call:
rank 0 (an isolated loss, the buffer holds only received forces) needs no model call at all
when the one-step prediction of every position is cached (:class:`OneStepCache`, computed once
per estimator and trace and reused across SNRs, thresholds and seeds); higher ranks build their
windows from the received forces and the values pushed for the earlier losses of their chain.
"""

from __future__ import annotations

import numpy as np

from ..windows import window_views
from .algorithm import MODES, RestorationResult
from .stream import Stream


def one_step_predictions(estimator, force, operator, L: int, batch: int = 65536) -> np.ndarray:
    """[n, 3] estimate of force[i] from the true history, for i >= L (NaN below)."""
    n = force.shape[0]
    out = np.full((n, 3), np.nan, dtype=np.float32)
    if n <= L:
        return out
    xt, xo, _ = window_views(np.asarray(force, np.float32), np.asarray(operator, np.float32), L)
    for a in range(0, xt.shape[0], batch):
        out[L + a:L + a + batch] = estimator.predict(xt[a:a + batch], xo[a:a + batch])
    return out


class OneStepCache:
    """One-step predictions per segment of a :class:`Stream`, computed on first use."""

    def __init__(self, estimator, stream: Stream, L: int):
        self.estimator, self.stream, self.L = estimator, stream, L
        self._pred: dict[int, np.ndarray] = {}

    def __getitem__(self, s: int) -> np.ndarray:
        if s not in self._pred:
            f, o = self.stream.segments[s]
            self._pred[s] = one_step_predictions(self.estimator, f, o, self.L)
        return self._pred[s]

    def fill(self) -> OneStepCache:
        for s in range(len(self.stream.segments)):
            self[s]
        return self


def restore_batched(force, operator, lost_idx, n_steps: int, estimator, L: int, thresholds,
                    mode: str = "paper", cache: np.ndarray | None = None,
                    return_stream: bool = False):
    """Restore the losses ``lost_idx`` (sorted local indices < n_steps) of one stream.

    Returns (lost, restored [len(thresholds)]) and, with ``return_stream``, the rendered force
    stream of each threshold ([len(thresholds), n_steps, 3]).
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}")
    thresholds = np.atleast_1d(np.asarray(thresholds, dtype=np.float64))
    idx = np.asarray(lost_idx, dtype=np.int64)
    K = idx.size
    force = np.asarray(force)
    streams = None
    if return_stream:
        streams = np.repeat(force[None, :n_steps].astype(np.float64), thresholds.size, axis=0)
    if K == 0:
        return (0, np.zeros(thresholds.size, dtype=np.int64)) + ((streams,) if return_stream
                                                                  else ())
    success = np.ones(n_steps, dtype=bool)
    success[idx] = False
    after = np.flatnonzero(success[L - 1:]) if n_steps >= L else np.array([], dtype=np.int64)
    s_star = L - 1 + int(after[0]) if after.size else n_steps   # buffer filled after s_star
    early = idx < s_star
    newchain = np.concatenate([[True], np.diff(idx) > L])
    ar = np.arange(K)
    rank = ar - np.maximum.accumulate(np.where(newchain, ar, 0))
    levels = [np.flatnonzero((rank == p) & ~early) for p in range(int(rank.max()) + 1)]
    offs = np.arange(-L, 0)

    def run(threshold: float | None):
        """One pass; threshold None (deployable) pushes every estimate."""
        pushed = np.zeros((K, 3), dtype=np.float32)
        err = np.full(K, np.inf)
        for p, sel in enumerate(levels):
            if sel.size == 0:
                continue
            i = idx[sel]
            if p == 0 and cache is not None:
                est = cache[i]
            else:
                win = force[i[:, None] + offs].astype(np.float32)
                for d in range(1, min(p, L) + 1):
                    k2 = sel - d
                    j = idx[k2]
                    rows = np.flatnonzero(i - j <= L)
                    win[rows, L - (i[rows] - j[rows])] = pushed[k2[rows]]
                ops = operator[i[:, None] + offs + 1].astype(np.float32)
                est = np.asarray(estimator.predict(win, ops), dtype=np.float32)
            e = np.abs(est.astype(np.float64) - force[i]).mean(axis=1)
            err[sel] = e
            keep = np.ones(sel.size, bool) if threshold is None else e <= threshold
            pushed[sel] = np.where(keep[:, None], est, 0.0)
        return pushed, err

    restored = np.zeros(thresholds.size, dtype=np.int64)
    if mode == "deployable":
        pushed, err = run(None)
        for t, T in enumerate(thresholds):
            restored[t] = int((err <= T).sum())
            if return_stream:
                streams[t, idx] = pushed
    else:
        for t, T in enumerate(thresholds):
            pushed, err = run(float(T))
            restored[t] = int((err <= T).sum())
            if return_stream:
                streams[t, idx] = pushed
    out = (K, restored)
    return out + ((streams,) if return_stream else ())


class StreamRestorer:
    """Restoration over a long run of steps on a :class:`Stream`, with a shared cache."""

    def __init__(self, estimator, stream: Stream, L: int, use_cache: bool = True):
        self.estimator, self.stream, self.L = estimator, stream, L
        self.cache = OneStepCache(estimator, stream, L) if use_cache else None

    def count(self, lost_steps: np.ndarray, thresholds, mode: str = "paper"):
        """(lost, restored [len(thresholds)]) over the lost steps of a run."""
        thresholds = np.atleast_1d(thresholds)
        restored = np.zeros(thresholds.size, dtype=np.int64)
        lost = 0
        for (q, s), k in self.stream.split(lost_steps).items():
            f, o = self.stream.segments[s]
            n = f.shape[0]
            c = self.cache[s] if self.cache is not None else None
            kk, r = restore_batched(f, o, k, n, self.estimator, self.L, thresholds, mode, c)
            lost += kk
            restored += r
        return lost, restored

    def result(self, lost_steps, steps: int, threshold: float, mode: str = "paper"):
        lost, restored = self.count(lost_steps, [threshold], mode)
        return RestorationResult(steps, lost, int(restored[0]))

    def loss_counter(self, threshold: float, mode: str = "paper", steps: int | None = None,
                     max_raw_plr: float = 0.05):
        """A ``loss_counter`` for :func:`xhap.link.min_snr`: losses left after restoration.

        Above ``max_raw_plr`` raw losses the point counts as failing without restoring (no
        estimator restores 99.98 % of a 5 % loss stream; it keeps the bisection fast).
        """

        def count(lost: np.ndarray, seed_index: int) -> int:
            if steps is not None and lost.size > max_raw_plr * steps:
                return int(lost.size)
            k, r = self.count(lost, [threshold], mode)
            return int(k - r[0])

        return count
