"""What a coded stream costs and how it feels: packet rate, perceptual error, outages.

* packet rate: packets per second, and the reduction against one packet per sample (1 kHz);
* perceptual error: the share of samples whose displayed force leaves the just-noticeable
  difference around the true one, ``|F^ - F| > k_jnd |F| + a`` (norms; the force JND is about
  7-10 %, Jones 1989 and Pang et al. 1991; ``a`` as the coder's floor), beside the paper's
  absolute criteria (mean absolute error per axis <= 0.05 N and <= 0.1 N);
* perceptual outages: the runs of consecutive samples outside the JND, in ms (count, p50,
  p99, longest).

Every figure is over the samples after the receiver's window has filled (t >= L).
"""

from __future__ import annotations

import numpy as np

from ..metrics import TABLE_THRESHOLDS


def outside_jnd(shown: np.ndarray, true: np.ndarray, k_jnd: float = 0.1,
                a: float = 0.02) -> np.ndarray:
    """[..., T] bool: the displayed force is noticeably off the true one. A display that an
    unstable restorer drove beyond float32's square root (~1.8e19 N) overflows to an infinite
    norm, which is outside the JND as it should be (numpy's overflow warning is silenced)."""
    with np.errstate(over="ignore"):
        return (np.linalg.norm(shown - true, axis=-1)
                > k_jnd * np.linalg.norm(true, axis=-1) + a)


def runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a 1-D mask."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


def stream_metrics(shown: np.ndarray, true: np.ndarray, sent: np.ndarray, rate_hz: float,
                   L: int, k_jnd: float = 0.1, a: float = 0.02) -> dict:
    """The figures of one stream: shown, true [T, 3]; sent [T] bool."""
    shown, true, sent = shown[L:], true[L:], np.asarray(sent[L:], bool)
    n = int(sent.size)
    out = outside_jnd(shown, true, k_jnd, a)
    e = np.abs(np.asarray(shown, np.float64) - true).mean(axis=1)
    r = np.round(runs(out) * (1000.0 / rate_hz), 6)      # ms, on the sample grid
    return {"samples": n, "packets": int(sent.sum()),
            "rate_hz": float(sent.sum() * rate_hz / max(n, 1)),
            "reduction": 1.0 - float(sent.mean()) if n else 0.0,
            "perceptual_error": float(out.mean()) if n else 0.0,
            "restoration_005": float((e <= TABLE_THRESHOLDS["restoration_005"]).mean()),
            "restoration_01": float((e <= TABLE_THRESHOLDS["restoration_01"]).mean()),
            "outages": int(r.size),
            "outage_ms_p50": float(np.percentile(r, 50)) if r.size else 0.0,
            "outage_ms_p99": float(np.percentile(r, 99)) if r.size else 0.0,
            "outage_ms_max": float(r.max()) if r.size else 0.0}
