"""Estimation metrics of paper Table II and its figures, in newtons.

For a sample i with estimate y^_i and truth y_i (3 axes):

* absolute error ``e_i = (1/3) sum_c |y^_ic - y_ic|`` (the paper's restoration criterion,
  Algorithm 2); restoration rate at T: the fraction of samples with ``e_i <= T``;
* relative error ``r_i = sum_c |y^_ic - y_ic| / sum_c |y_ic|``, over the samples with
  ``(1/3) sum_c |y_ic| > tau`` (tau = 0.01 N; near-zero forces make relative errors
  meaningless and are left out); relative restoration at p: the fraction with ``r_i <= p``;
* MSE: ``mean_{i,c} (y^_ic - y_ic)^2`` in N^2.

Table II averages each metric over activities (a macro average); ``per_activity`` holds each.
"""

from __future__ import annotations

import numpy as np

TABLE_KEYS = ("mse", "restoration_005", "restoration_01", "rel_restoration_10",
              "rel_restoration_20")
# The thresholds of Table II's restoration columns, by key: the paper's definition of that table
# (absolute error in N, relative error as a fraction), so they are named here once, beside the
# keys that carry them, not configured (the link experiments' T_thr grid is [restoration]).
TABLE_THRESHOLDS = {"restoration_005": 0.05, "restoration_01": 0.1,
                    "rel_restoration_10": 0.10, "rel_restoration_20": 0.20}
ABS_KEYS = ("restoration_005", "restoration_01")     # on the absolute error


def abs_error(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    return np.abs(np.asarray(pred, np.float64) - np.asarray(true, np.float64)).mean(axis=1)


def rel_error(pred, true, tau: float = 0.01) -> np.ndarray:
    pred, true = np.asarray(pred, np.float64), np.asarray(true, np.float64)
    mag = np.abs(true).sum(axis=1)
    keep = mag / 3.0 > tau
    return np.abs(pred - true).sum(axis=1)[keep] / mag[keep]


def restored_share(restored: int, lost: int) -> float:
    """The share of lost packets that were restored; 1.0 when nothing was lost (no loss went
    unrestored, and the effective PLR equals the raw PLR of 0). The one convention of the
    package (Algorithm 2 results and the UDP demo's summary both use it)."""
    return restored / lost if lost > 0 else 1.0


def table_metrics(pred, true, tau: float = 0.01) -> dict[str, float]:
    pred, true = np.asarray(pred, np.float64), np.asarray(true, np.float64)
    e = abs_error(pred, true)
    r = rel_error(pred, true, tau)
    out = {"mse": float(((pred - true) ** 2).mean())}
    for k, T in TABLE_THRESHOLDS.items():
        v = e if k in ABS_KEYS else r
        out[k] = float((v <= T).mean()) if v.size else 0.0
    return out


def by_activity(pred, true, activities, tau: float = 0.01) -> dict:
    """{key: macro average over activities, ..., "per_activity": {activity: {key: value}}}."""
    activities = np.asarray(activities)
    per = {a: table_metrics(pred[activities == a], true[activities == a], tau)
           for a in dict.fromkeys(activities.tolist())}
    out = {k: float(np.mean([m[k] for m in per.values()])) for k in TABLE_KEYS}
    out["per_activity"] = per
    return out


def rolling_mse(pred, true, window: int = 5000) -> np.ndarray:
    """[n - window + 1] moving average of the per-sample squared error (mean over axes)."""
    se = ((np.asarray(pred, np.float64) - np.asarray(true, np.float64)) ** 2).mean(axis=1)
    if se.size < window:
        return np.array([se.mean()]) if se.size else se
    c = np.concatenate([[0.0], np.cumsum(se)])
    return (c[window:] - c[:-window]) / window


def restoration_curve(pred, true, thresholds) -> np.ndarray:
    e = np.sort(abs_error(pred, true))
    return np.searchsorted(e, np.asarray(thresholds), side="right") / max(e.size, 1)


def easy_hard(pred, true, threshold: float | None = TABLE_THRESHOLDS["restoration_005"],
              smooth: int = 50,
              hard_share: float = 0.1) -> dict:
    """Split samples into hard (the ``smooth``-sample moving mean of the abs error above
    ``threshold``) and easy regions and report the mean |force rate| and |force jerk| (N/step,
    N/step^2, mean over axes) of each (Sec. IV-C). The samples must be consecutive; ``pred``
    and ``true`` may be lists of such segments (no difference across their joins).

    ``threshold=None``: the hard regions are the ``hard_share`` of samples with the largest
    smoothed error (the paper names no threshold, and a fixed one leaves an accurate model no
    hard region at all). The first sample of a segment has no rate and the first two no jerk:
    they are left out."""
    preds = pred if isinstance(pred, list) else [pred]
    trues = true if isinstance(true, list) else [true]
    k = np.ones(smooth) / smooth
    sm, rate, jerk, valid = [], [], [], []
    for p, t in zip(preds, trues):
        f = np.asarray(t, np.float64)
        sm.append(np.convolve(abs_error(p, f), k, mode="same"))
        r, j = np.zeros(len(f)), np.zeros(len(f))
        r[1:] = np.abs(np.diff(f, axis=0)).mean(axis=1)
        j[2:] = np.abs(np.diff(f, n=2, axis=0)).mean(axis=1)
        rate.append(r)
        jerk.append(j)
        valid.append(np.arange(len(f)) >= 2)
    sm, rate, jerk, valid = (np.concatenate(x) for x in (sm, rate, jerk, valid))
    if threshold is None:
        threshold = float(np.quantile(sm[valid], 1.0 - hard_share)) if valid.any() else 0.0
    hard = sm > threshold

    def stats(m):
        m = m & valid
        return {"fraction": float(m.sum() / max(valid.sum(), 1)),
                "force_rate": float(rate[m].mean()) if m.any() else 0.0,
                "force_jerk": float(jerk[m].mean()) if m.any() else 0.0}

    return {"hard": stats(hard), "easy": stats(~hard), "mask": hard,
            "threshold": float(threshold)}
