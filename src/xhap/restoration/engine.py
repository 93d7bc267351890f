"""Batched restoration engine, equal to :func:`restore_loop` (property-tested).

Within a stream, a lost sample i depends on earlier losses only through the buffer, i.e. on
losses j with i - L <= j < i. Sorting the losses and cutting them into chains (a new chain where
the gap to the previous loss exceeds L), the k-th loss of a chain depends only on losses of
lower rank in the same chain. So all losses of the same rank are estimated in one batched call:
rank 0 (an isolated loss, the buffer holds only received forces) reads the one-step prediction
of its position from :class:`OneStepCache` (filled lazily, kept across SNRs, thresholds and
seeds); higher ranks build their windows from the received forces and the values pushed for the
earlier losses of their chain, and are memoised by chain prefix (:class:`ChainMemo`).

Counting against a limit (:meth:`StreamRestorer.unrestored`, the min-SNR search's counter): the
search only asks whether more than ``limit`` losses stay unrestored. Chains are independent, so
the losses go through the engine in time order, in blocks of whole chains (about
:data:`FIRST_BLOCK` losses, then twice as many each time), and within a block a pass stops
after the rank level at which the failures so far (the losses before the buffer filled, never
restored, and the estimated ones outside the threshold) exceed what the limit leaves. Failures
only accumulate, so the count is exact when it is <= limit and a lower bound above the limit
otherwise: the search's decisions are those of a full count. At a raw PLR near 100 % the
unfilled buffer alone exceeds the limit before any model call; at a few per cent the first
block decides without touching the rest of the run.
"""

from __future__ import annotations

import numpy as np

from ..handover import of
from .algorithm import MODES
from .stream import Stream

# chained-loss estimates (and 4x as many prefix nodes) kept per restorer before a clear
MEMO_LIMIT = 300_000
FIRST_BLOCK = 4096     # losses in the first block of a count against a limit (then doubling)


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


class ChainMemo:
    """Estimates of chained losses, kept across calls: with common random numbers an SNR
    search meets the same chains at every step. A loss's window is fixed by the positions of
    the earlier losses of its chain and by which of them pushed their estimate (the rest
    pushed zero), whatever the mode and threshold that decided it; so a chain prefix is named
    by a node of a trie (rank 0: ``-1 - position``; rank p: the node of (the rank p-1 loss's
    node, whether it pushed its estimate, position)), a key of constant size however long the
    chain, and ``est`` maps a node to the estimate, shared by every threshold and mode."""

    def __init__(self):
        self.nodes: dict[tuple[int, bool, int], int] = {}
        self.est: dict[int, np.ndarray] = {}
        self.predicted = 0          # chained estimates computed (not found in the memo)

    def __len__(self) -> int:
        return len(self.est)

    @property
    def full(self) -> bool:
        return len(self.est) > MEMO_LIMIT or len(self.nodes) > 4 * MEMO_LIMIT

    def clear(self) -> None:
        self.nodes.clear()
        self.est.clear()

    def extend(self, parents: np.ndarray, kept: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """The nodes of the prefixes that add ``pos`` to the prefixes ``parents`` whose last
        loss pushed its estimate (``kept``) or zero."""
        d = self.nodes
        out = np.empty(pos.size, np.int64)
        for j, key in enumerate(zip(parents.tolist(), kept.tolist(), pos.tolist())):
            n = d.get(key)
            if n is None:
                n = d[key] = len(d)
            out[j] = n
        return out


def _first_fill(lost_local: np.ndarray, n_steps: int, L: int) -> int:
    """Index of the first received sample at or after L-1 (the buffer is filled after it)."""
    k = lost_local[lost_local >= L - 1]
    # the losses from L-1 on form a run L-1, L, ..., L-1+r-1 of length r: the first success
    # is at L-1+r (or never, within n_steps)
    run = int(np.sum(k == (L - 1) + np.arange(k.size))) if k.size else 0
    return min(L - 1 + run, n_steps)


def _restore(force, operator, pos, chain_start, early, L, thresholds, mode, estimator,
             cache=None, want_pushed=False, memo: ChainMemo | None = None,
             allow: float | None = None, handover=None):
    """Core of the engine over many independent streams at once.

    pos [K]: positions of the losses in ``force``/``operator`` (sorted within each stream);
    chain_start [K]: a loss that starts a chain (first of its stream, or gap > L);
    early [K]: losses before the buffer filled (they push zero).
    Returns failed [len(thresholds)], the losses not restored (and the pushed values per
    threshold).

    ``allow``: a pass stops after the first rank level at which its failures so far exceed
    ``allow`` (one pass per threshold in paper mode; deployable mode, one pass for all, stops
    once every threshold's count does), and its count is then that lower bound, > ``allow`` (the
    pushed values are then incomplete). None: every level.

    ``memo`` keeps the estimates of chained losses (see :class:`ChainMemo`), so a chain that
    an SNR search meets again (common random numbers), or another threshold or mode that
    pushed the same values before, costs no model call.

    ``handover`` (:mod:`.handover`; None: the estimator's own) decides what is shown and
    scored (the values returned for the streams are the shown ones); the chains' windows keep
    the estimator's own values, as :func:`~.algorithm.restore_loop`'s buffer does.
    """
    K = pos.size
    ar = np.arange(K)
    first = np.maximum.accumulate(np.where(chain_start, ar, 0))
    rank = ar - first
    ho = of(estimator) if handover is None else handover
    if ho.active:     # each loss's place in its run of consecutive losses, and the force held
        new_run = chain_start | np.concatenate([[True], np.diff(pos) != 1])
        run_k = ar - np.maximum.accumulate(np.where(new_run, ar, 0)) + 1
        hold_at = pos - run_k
    order = np.argsort(rank, kind="stable")
    rs = rank[order]
    cuts = np.flatnonzero(np.diff(rs)) + 1
    starts, ends = np.concatenate([[0], cuts]), np.concatenate([cuts, [K]])
    n_early = int(early.sum())
    offs = np.arange(-L, 0)

    def levels():
        """(rank, the level's losses) in rank order, made as they are asked for: a chain of
        1e6 losses costs nothing beyond the levels a stopped pass reaches."""
        for a, b in zip(starts, ends):
            yield int(rs[a]), order[a:b]

    def stop(fails) -> bool:
        return allow is not None and bool(np.all(fails > allow))

    def run(push_T, ts):
        """One pass; push_T: the threshold that decides the pushes (None: push every
        estimate); returns the shown values and the failures at each of ``ts``."""
        pushed = np.zeros((K, 3), dtype=np.float32)
        shown = pushed if not ho.active else np.zeros((K, 3), dtype=np.float32)
        kept = np.zeros(K, bool)            # pushed its estimate (early losses push zero)
        nodes = np.empty(K, np.int64) if memo is not None else None
        fails = np.full(len(ts), n_early, dtype=np.int64)
        if stop(fails):
            return shown, fails
        for p, lv in levels():
            if nodes is not None:
                nodes[lv] = (-1 - pos[lv]) if p == 0 else memo.extend(nodes[lv - 1],
                                                                     kept[lv - 1], pos[lv])
            sel = lv[~early[lv]]
            if sel.size == 0:
                continue
            i = pos[sel]
            if p == 0 and cache is not None:
                est = cache(i)
            elif memo is not None:
                keys = nodes[sel].tolist()
                hit = np.array([kk in memo.est for kk in keys], dtype=bool)
                est = np.empty((sel.size, 3), np.float32)
                if hit.any():
                    est[hit] = [memo.est[kk] for kk, h in zip(keys, hit) if h]
                miss = np.flatnonzero(~hit)
                if miss.size:
                    est[miss] = _predict_chained(force, operator, pos, sel[miss], p, L, offs,
                                                 pushed, estimator)
                    memo.predicted += miss.size
                    for m in miss.tolist():
                        memo.est[keys[m]] = est[m]
            else:
                est = _predict_chained(force, operator, pos, sel, p, L, offs, pushed, estimator)
            e = np.abs(est.astype(np.float64) - force[i]).mean(axis=1)
            keep = np.ones(sel.size, bool) if push_T is None else e <= push_T
            pushed[sel] = np.where(keep[:, None], est, 0.0)
            kept[sel] = keep
            if ho.active:               # scored, and shown, is the handed-over value
                sh = ho.show(est, force[hold_at[sel]], run_k[sel])
                e = np.abs(sh.astype(np.float64) - force[i]).mean(axis=1)
                ok = np.ones(sel.size, bool) if push_T is None else e <= push_T
                shown[sel] = np.where(ok[:, None], sh, 0.0)
            fails += [int(np.count_nonzero(~(e <= T))) for T in ts]
            if stop(fails):
                break
        return shown, fails

    failed = np.zeros(thresholds.size, dtype=np.int64)
    all_pushed = []
    if mode == "deployable":
        pushed, failed[:] = run(None, thresholds.tolist())
        all_pushed = [pushed] * thresholds.size
    else:
        for t, T in enumerate(thresholds.tolist()):
            pushed, f = run(T, [T])
            failed[t] = f[0]
            all_pushed.append(pushed)
    return (failed, all_pushed) if want_pushed else failed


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
                    mode: str = "paper", cache=None, return_stream: bool = False,
                    handover=None):
    """Restore the losses ``lost_idx`` (sorted local indices < n_steps) of one stream.

    Returns (lost, restored [len(thresholds)]) and, with ``return_stream``, the rendered force
    stream of each threshold ([len(thresholds), n_steps, 3]). ``cache(i)`` may return the
    one-step predictions at positions i (rank-0 losses then need no model call).
    ``handover``: see :func:`_restore`.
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
    failed, pushed = _restore(force, operator, idx, chain_start, early, L, thresholds, mode,
                              estimator, cache, want_pushed=True, handover=handover)
    restored = K - failed
    if return_stream:
        for t in range(thresholds.size):
            streams[t, idx] = pushed[t]
        return K, restored, streams
    return K, restored


def blocks(chain_start: np.ndarray, first: int):
    """(a, b) index ranges of whole chains in order: the first of at least ``first`` losses
    (or all), each next one of at least twice the previous target."""
    K = chain_start.size
    cs = np.flatnonzero(chain_start)
    a, size = 0, max(1, int(first))
    while a < K:
        j = int(np.searchsorted(cs, a + size))      # the first chain start at or after a+size
        b = int(cs[j]) if j < cs.size else K
        yield a, b
        a, size = b, 2 * size


class StreamRestorer:
    """Restoration over a long run of steps on a :class:`Stream`, with a shared cache."""

    def __init__(self, estimator, stream: Stream, L: int, use_cache: bool = True):
        from ..estimators.spec import require_window

        self.estimator, self.stream, self.L = estimator, stream, require_window(estimator, L)
        self.cache = OneStepCache(estimator, stream, L) if use_cache else None
        self.memo: ChainMemo | None = ChainMemo() if use_cache else None
        self.first_block = FIRST_BLOCK       # losses in the first block of a limited count

    def losses(self, lost_steps: np.ndarray):
        """(pos, chain_start, early) of the lost steps of a run, in time order: every (pass,
        segment) is its own stream, its first loss starts a chain."""
        groups = self.stream.split(lost_steps)
        if not groups:
            z = np.zeros(0, np.int64)
            return z, z.astype(bool), z.astype(bool)
        pos, start, early = [], [], []
        for (_q, s), k in groups.items():           # keys in time order (pass, segment)
            n = int(self.stream.lengths[s])
            pos.append(self.stream.starts[s] + k)
            start.append(np.concatenate([[True], np.diff(k) > self.L]))
            early.append(k < _first_fill(k, n, self.L))
        return np.concatenate(pos), np.concatenate(start), np.concatenate(early)

    def _engine(self, pos, start, early, thresholds, mode, allow=None) -> np.ndarray:
        cache = self.cache.get if self.cache is not None else None
        return _restore(self.stream.force, self.stream.operator, pos, start, early, self.L,
                        thresholds, mode, self.estimator, cache, memo=self.memo, allow=allow)

    def _check(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}")
        if self.memo is not None and self.memo.full:
            self.memo.clear()

    def count(self, lost_steps: np.ndarray, thresholds, mode: str = "paper"):
        """(lost, restored [len(thresholds)]) over the lost steps of a run: every (pass,
        segment) is its own stream, and all of them go through one engine call, so each
        chain rank costs one model call for the whole run."""
        self._check(mode)
        thresholds = np.atleast_1d(np.asarray(thresholds, dtype=np.float64))
        pos, start, early = self.losses(lost_steps)
        if pos.size == 0:
            return 0, np.zeros(thresholds.size, dtype=np.int64)
        return int(pos.size), pos.size - self._engine(pos, start, early, thresholds, mode)

    def unrestored(self, lost_steps: np.ndarray, threshold: float, mode: str = "paper",
                   limit: float | None = None) -> int:
        """The lost steps not restored at ``threshold``. With a ``limit`` the count is exact
        when it is <= limit, and otherwise a lower bound that exceeds it: the losses go
        through the engine in time-ordered blocks of whole chains, and the count stops once
        the failures so far exceed the limit (module docstring)."""
        self._check(mode)
        th = np.array([float(threshold)])
        pos, start, early = self.losses(lost_steps)
        if pos.size == 0:
            return 0
        if limit is None:
            return int(self._engine(pos, start, early, th, mode)[0])
        total = 0
        for a, b in blocks(start, self.first_block):
            total += int(self._engine(pos[a:b], start[a:b], early[a:b], th, mode,
                                      allow=limit - total)[0])
            if total > limit:
                break
        return total

    def loss_counter(self, threshold: float, mode: str = "paper"):
        """A ``loss_counter`` for :func:`xhap.link.min_snr`: ``count(lost, seed_index,
        limit)``, the losses left after restoration, exact up to ``limit`` and above it a
        lower bound that exceeds it (:meth:`unrestored`); any raw PLR is restored."""

        def count(lost: np.ndarray, seed_index: int, limit: float | None = None) -> int:
            return self.unrestored(lost, threshold, mode, limit)

        return count
