"""Haptic signal features of paper Sec. IV-C: force rate and jerk, per-activity summaries.

Rate and jerk are the first and second differences of the force, per step (N/step, N/step^2),
as the paper reports them; multiply by the rate (1 kHz) or its square for N/s and N/s^2.
"""

from __future__ import annotations

import numpy as np

from .traces.schema import Trace


def force_rate(force: np.ndarray) -> np.ndarray:
    """[n-1, 3] first difference of the force (N/step)."""
    return np.diff(force, n=1, axis=0)


def force_jerk(force: np.ndarray) -> np.ndarray:
    """[n-2, 3] second difference of the force (N/step^2)."""
    return np.diff(force, n=2, axis=0)


def summary(trace: Trace) -> dict:
    f = trace.force
    r, j = np.abs(force_rate(f)), np.abs(force_jerk(f))
    mag = np.linalg.norm(f, axis=1)
    out = {
        "samples": len(trace),
        "force_abs_max_n": float(np.abs(f).max()) if len(trace) else 0.0,
        "force_norm_mean_n": float(mag.mean()),
        "force_rate_mean": [float(v) for v in r.mean(axis=0)],
        "force_rate_p99": [float(v) for v in np.percentile(r, 99, axis=0)],
        "force_jerk_mean": [float(v) for v in j.mean(axis=0)],
        "force_jerk_p99": [float(v) for v in np.percentile(j, 99, axis=0)],
    }
    if trace.contact is not None:
        out["contact_fraction"] = float((trace.contact > 0).mean())
    return out


def per_activity(traces: list[Trace]) -> dict[str, dict]:
    """Summaries of the concatenated sessions of each activity."""
    groups: dict[str, list[Trace]] = {}
    for t in traces:
        groups.setdefault(t.activity, []).append(t)
    out = {}
    for a, ts in groups.items():
        rates = np.concatenate([np.abs(force_rate(t.force)) for t in ts])
        jerks = np.concatenate([np.abs(force_jerk(t.force)) for t in ts])
        out[a] = {"sessions": len(ts), "samples": int(sum(len(t) for t in ts)),
                  "force_abs_max_n": float(max(np.abs(t.force).max() for t in ts)),
                  "force_rate_mean": float(rates.mean()), "force_jerk_mean": float(jerks.mean())}
    return out
