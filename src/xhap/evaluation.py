"""Evaluate estimators on the validation windows of a split (paper Table II accuracy).

Each estimator is fed windows of its own length (its weights' window, or ``default_window`` for
the receivers that take any); all of them are scored on the same targets, so a table that mixes
windows still compares like with like.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import handover as _ho
from .config import Config
from .estimators.spec import window_of
from .handover import of
from .metrics import ABS_KEYS, TABLE_THRESHOLDS, abs_error, by_activity
from .windows import Split, WindowSet

VAL_STRIDE = 10  # every 10th validation window: 50,000 windows for the default dataset


@dataclass
class Windows:
    force: np.ndarray      # [N, L, 3]
    operator: np.ndarray   # [N, L, 6]
    target: np.ndarray     # [N, 3]
    activity: np.ndarray   # [N] str

    @property
    def L(self) -> int:
        return int(self.force.shape[1])

    def last(self, L: int) -> Windows:
        """The same targets with only the last ``L`` steps of each window (L <= self.L)."""
        if L > self.L:
            raise ValueError(f"windows of {self.L} cannot feed an estimator of window {L}")
        return Windows(self.force[:, -L:], self.operator[:, -L:], self.target, self.activity)


def default_split(cfg: Config, progress=None) -> Split:
    """The split of the configured dataset (``data.source``; empty: the built-in one)."""
    from .datasets import open_dataset

    return open_dataset(cfg, progress=progress).split


def windows_of(traces, L: int, stride: int = 1) -> Windows:
    ws = WindowSet(traces, L, 1, stride=stride)
    xt, xo, y = ws.gather(np.arange(len(ws)))
    return Windows(xt, xo, y[:, 0], ws.activity[ws.session])


def windows_for(ests, traces, default_window: int, stride: int = 1) -> Windows:
    """Windows long enough for every estimator in ``ests`` (the longest window among them)."""
    L = max(window_of(e, default_window) for e in ests)
    return windows_of(traces, L, stride)


def predict(est, w: Windows, default_window: int | None = None) -> np.ndarray:
    """``est``'s one-step predictions on ``w``, each fed the window length it was built for."""
    L = window_of(est, default_window or w.L)
    v = w.last(L)
    return est.predict(v.force, v.operator)


def evaluate(est, w: Windows, tau: float = 0.01, default_window: int | None = None) -> dict:
    return score(est, predict(est, w, default_window), w, tau, default_window)


def score(est, pred: np.ndarray, w: Windows, tau: float = 0.01,
          default_window: int | None = None) -> dict:
    """:func:`evaluate`'s result for ``est``'s estimates ``pred`` [N, 3] of ``w``."""
    out = by_activity(pred, w.target, w.activity, tau)
    out["windows"] = int(w.target.shape[0])
    out["blocks_005"] = restored_blocks(pred, w.target, w.activity)
    out["params"] = est.num_params()
    out["window"] = window_of(est, default_window or w.L)
    return out


# Restoration shares are means over windows of a force that moves at ~10 Hz and errs in runs
# (contact phases of seconds): neighbouring windows are far from independent, so a binomial
# standard error with n = the window count understates the spread. The spread is taken from
# BLOCKS contiguous blocks per activity instead (the method of batch means: the variance the
# non-overlapping block bootstrap converges to, without its resampling noise); 20 blocks are
# 5 s each on the built-in 100-s sessions, longer than the runs of errors (docs/estimators.md,
# "How sure a verdict is").
BLOCKS = 20


def restored_blocks(pred, true, activities,
                    threshold: float = TABLE_THRESHOLDS["restoration_005"],
                    blocks: int = BLOCKS) -> dict:
    """{activity: [[restored, windows] per contiguous block]} at the paper's criterion
    (mean absolute error per axis <= ``threshold``), the windows in their time order."""
    ok = abs_error(pred, true) <= threshold
    activities = np.asarray(activities)
    out = {}
    for a in dict.fromkeys(activities.tolist()):
        parts = np.array_split(ok[activities == a], min(blocks, int((activities == a).sum())))
        out[a] = [[int(p.sum()), int(p.size)] for p in parts if p.size]
    return out


def block_spread(a: dict, b: dict) -> float:
    """Two standard errors of the macro-averaged (over activities) difference of two
    receivers' restoration shares on the same windows, from their paired blocks
    (:func:`restored_blocks`): per activity the standard error of the block differences' mean
    (weighted by the block sizes), combined over activities as the macro average is."""
    var = []
    for act, blocks in a.items():
        x, y = np.asarray(blocks, float), np.asarray(b[act], float)
        if x.shape != y.shape or not np.array_equal(x[:, 1], y[:, 1]):
            raise ValueError(f"the two receivers were scored on other windows ({act})")
        n = x[:, 1]
        d = (x[:, 0] - y[:, 0]) / n                       # each block's difference of shares
        k = d.size
        if k < 2:
            return float("inf")
        w = n / n.sum()
        mean = float((w * d).sum())
        # the ratio estimator's variance: sum w^2 (d - mean)^2, times k / (k - 1)
        var.append(float((w ** 2 * (d - mean) ** 2).sum()) * k / (k - 1))
    return 2.0 * float(np.sqrt(np.sum(var))) / len(var)


HORIZON_STEPS = (1, 2, 5, 10, 20, 50)


def rollout(est, force: np.ndarray, operator: np.ndarray, steps: int,
            handover=None) -> np.ndarray:
    """Fill a burst of ``steps`` lost samples autoregressively (paper Algorithm 2, deployable):
    force [B, L, 3] the received history, operator [B, L + steps - 1, 6] the true operator
    states; each estimate is pushed into the force window for the next. -> [B, steps, 3],
    what is shown: the estimates after the hand-over (:mod:`xhap.handover`; None:
    the estimator's own; the window keeps the estimates)."""
    L = force.shape[1]
    window = np.array(force, np.float32)
    out = np.empty((force.shape[0], steps, 3), np.float32)
    for h in range(steps):
        p = est.predict(window, np.ascontiguousarray(operator[:, h:h + L], np.float32))
        out[:, h] = p
        window = np.concatenate([window[:, 1:], p[:, None].astype(np.float32)], axis=1)
    ho = of(est) if handover is None else handover
    return ho.show(out, np.asarray(force, np.float32)[:, -1:], np.arange(1, steps + 1)[None])


def horizon(est, traces, default_window: int, steps=HORIZON_STEPS, stride: int = 100) -> dict:
    """Error against the number of steps since the last received packet: from every
    ``stride``-th window a burst of ``max(steps)`` losses is restored autoregressively and the
    h-th lost sample scored. ``{"steps", "mse", "restoration_005", "restoration_01",
    "per_activity": {activity: {...}}}``."""
    ws = horizon_windows(traces, window_of(est, default_window), steps, stride)
    pred = horizon_rollouts(est, ws, steps)
    return horizon_score(pred, ws, steps)


def horizon_windows(traces, L: int, steps=HORIZON_STEPS, stride: int = 100) -> WindowSet:
    """The bursts :func:`horizon` restores: every ``stride``-th window of ``L`` steps with the
    ``max(steps)`` samples after it."""
    return WindowSet(traces, L, max(steps), stride=stride)


def horizon_rollouts(est, ws: WindowSet, steps=HORIZON_STEPS, rows=None) -> np.ndarray:
    """The rollouts of the bursts ``rows`` of ``ws`` (default: all) -> [n, max(steps), 3].
    Each burst is restored alone (every row of a batch is), so the rows of a part equal those
    of the whole."""
    idx = np.arange(len(ws)) if rows is None else np.asarray(rows)
    xt, xo, _ = ws.gather(idx)
    return rollout(est, xt, xo, max(steps))


def horizon_score(pred: np.ndarray, ws: WindowSet, steps=HORIZON_STEPS) -> dict:
    """:func:`horizon`'s scores of the rollouts ``pred`` [len(ws), max(steps), 3]."""
    _, _, y = ws.gather(np.arange(len(ws)))
    acts = ws.activity[ws.session]
    idx = [h - 1 for h in steps]

    def score(mask) -> dict:
        d = pred[mask][:, idx].astype(np.float64) - y[mask][:, idx]
        e = np.abs(d).mean(axis=2)                       # [n, steps] the paper's criterion
        return {"steps": list(steps), "mse": (d ** 2).mean(axis=(0, 2)).tolist(),
                **{k: (e <= TABLE_THRESHOLDS[k]).mean(axis=0).tolist() for k in ABS_KEYS}}

    out = score(np.ones(len(acts), bool))
    out["per_activity"] = {a: score(acts == a) for a in dict.fromkeys(acts.tolist())}
    out["windows"] = int(len(acts))
    return out


def best_receivers(results: dict, kinds: dict) -> dict:
    """Which receiver to use, from Table II metrics of several estimators on the same windows:
    the highest restoration at 0.05 N (then the lowest MSE) per activity and on average, and
    whether the best learned one beats the best classical one by more than the sampling spread
    (two standard errors of the difference of the two restoration shares, from contiguous
    blocks of windows: :func:`block_spread`)."""
    def key(n, m):
        return (m["restoration_005"], -m["mse"])

    overall = max(results, key=lambda n: key(n, results[n]))
    acts = list(next(iter(results.values()))["per_activity"])
    per = {a: max(results, key=lambda n: key(n, results[n]["per_activity"][a])) for a in acts}
    out = {"overall": overall, "per_activity": per, "criterion": "restoration_005, then mse"}
    learned = [n for n in results if kinds.get(n) == "learned"]
    classical = [n for n in results if kinds.get(n) in ("fixed", "fitted")]
    # the verdict needs the per-block counts (a score from before they were kept has none)
    if learned and classical and all("blocks_005" in results[n] for n in learned + classical):
        bl = max(learned, key=lambda n: key(n, results[n]))
        bc = max(classical, key=lambda n: key(n, results[n]))
        pl, pc = results[bl]["restoration_005"], results[bc]["restoration_005"]
        spread = block_spread(results[bl]["blocks_005"], results[bc]["blocks_005"])
        out.update(best_learned=bl, best_classical=bc, margin=pl - pc, spread=spread,
                   spread_method=f"batch means over {BLOCKS} contiguous blocks per activity",
                   learned_beats_classical=bool(pl - pc > spread))
    return out


def select_best(ds, weights_dir: str | None = None, world: str | None = None,
                default_window: int = 20, stride: int = 20, names=None,
                handover: tuple = ("auto", 0)) -> tuple[str, dict]:
    """The receiver the *selection* split favours (``ds.split.val``, never the reported one):
    every estimator (or ``names``) with its weights from ``weights_dir`` (else the shipped
    ones), scored one step ahead on every ``stride``-th selection window; the choice is
    :func:`best_receivers`' overall winner. Returns (name, that verdict).

    Where the split has no selection part of its own (``ds.split.val_is_test``: a two-way
    split, e.g. a user's dataset with two repetitions per activity; the built-in data is split
    three ways), the selection and the reported sessions are the same; callers say so
    (``teleop --model best`` warns)."""
    from .estimators import resolve
    from .estimators.loading import load_for

    ests = {n: load_for(n, weights_dir, ds, world, *handover)[0] for n in resolve(names)}
    verdict = selection_verdict(ests, ds.split, default_window, stride)
    return verdict["overall"], verdict


def selection_verdict(ests: dict, split: Split, default_window: int = 20,
                      stride: int = 100) -> dict:
    """:func:`best_receivers` over the receivers ``ests`` ({name: estimator}) on every
    ``stride``-th window of ``split``'s selection sessions, scored as the run reports them
    (Table II's criterion, restoration at 0.05 N, then MSE) on what each shows for an
    isolated loss (one step ahead, after its hand-over: :mod:`xhap.handover`).
    The verdict says which split and horizon it ranked on."""
    from .estimators import REGISTRY

    w = windows_for(ests.values(), split.val, default_window, stride=stride)
    rows = {}
    for n, e in ests.items():
        hold = w.last(window_of(e, default_window)).force[:, -1]
        pred = of(e).show(predict(e, w, default_window), hold, np.ones(len(hold)))
        rows[n] = score(e, pred, w, default_window=default_window)
    verdict = best_receivers(rows, {n: REGISTRY[n].kind for n in rows if n in REGISTRY})
    verdict.update(split="test (the dataset has no selection sessions of its own)"
                   if split.val_is_test else "val",
                   horizon="one step ahead (an isolated loss, k = 1)", windows=len(w.target))
    return verdict


def choose_handover(est, traces, window: int, threshold: float = _ho.THRESHOLD,
                    horizon: int = _ho.HORIZON, stride: int = _ho.STRIDE):
    """(the hand-over, its record) of :func:`xhap.handover.choose` on bursts of
    ``horizon`` losses from every ``stride``-th window of the selection sessions ``traces``
    (the burst horizon metric's rollouts, the receiver alone)."""
    ws = horizon_windows(traces, window, (horizon,), stride)
    xt, xo, y = ws.gather(np.arange(len(ws)))
    pred = rollout(est, xt, xo, horizon, handover=_ho.NONE)
    choice, rec = _ho.choose(pred, xt[:, -1], y, threshold)
    return choice, {**rec, "stride": stride}
