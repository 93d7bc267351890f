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


CONTACT_FORCE_N = 0.05    # recordings without contact flags: in contact where |F| exceeds this


def regime(traces: list[Trace]) -> dict:
    """The statistics that tell a rendered (virtual) world from a sensed (robot) one, over the
    concatenated sessions:

    * ``contact_share``: samples in contact (the simulator's flags, else |F| > 0.05 N);
    * ``df_p50_n``, ``df_p99_n``, ``df_share_above_005``, ``df_share_above_01``: the one-step
      change |F[t] - F[t-1]| (Euclidean norm, N);
    * ``zoh_restored_005``, ``zoh_restored_01``: the share of samples a zero-order hold restores
      at one step under the paper's criterion (mean absolute error over the axes <= T);
    * ``free_force_p50_n``: |F| at rest in free space (median out of contact: 0 when rendered,
      sensor noise and offset when sensed);
    * ``peak_force_n``: the largest |F|;
    * ``zero_share``: samples whose force is exactly zero on every axis;
    * ``rate_mean``, ``jerk_mean`` (and ``rate_contact``, ``jerk_contact`` over samples in
      contact): mean over axes of |first| and |second difference| (N/step, N/step^2), the
      definition of Sec. IV-C and :func:`xhap.metrics.easy_hard`; ``rate_p50``, ``rate_p99``:
      percentiles of that one-step change.
    """
    df, dmean, mags, free, contact = [], [], [], [], []
    jerk, c1, c2, zero = [], [], [], []
    for t in traces:
        d = np.diff(t.force, axis=0)
        df.append(np.linalg.norm(d, axis=1))
        dmean.append(np.abs(d).mean(axis=1))
        jerk.append(np.abs(np.diff(t.force, n=2, axis=0)).mean(axis=1))
        zero.append(~np.any(t.force != 0.0, axis=1))
        mag = np.linalg.norm(t.force, axis=1)
        mags.append(mag)
        c = t.contact > 0 if t.contact is not None else mag > CONTACT_FORCE_N
        contact.append(c)
        c1.append(c[1:])
        c2.append(c[2:])
        free.append(mag[~c])
    df, dmean, mag, c = (np.concatenate(x) for x in (df, dmean, mags, contact))
    jerk, c1, c2, zero = (np.concatenate(x) for x in (jerk, c1, c2, zero))
    free = np.concatenate(free)

    def mean(x, m=None):
        x = x if m is None else x[m]
        return float(x.mean()) if x.size else 0.0

    return {"samples": int(mag.size), "contact_share": float(c.mean()),
            "df_p50_n": float(np.percentile(df, 50)), "df_p99_n": float(np.percentile(df, 99)),
            "df_share_above_005": float((df > 0.05).mean()),
            "df_share_above_01": float((df > 0.1).mean()),
            "zoh_restored_005": float((dmean <= 0.05).mean()),
            "zoh_restored_01": float((dmean <= 0.1).mean()),
            "free_force_p50_n": float(np.median(free)) if free.size else 0.0,
            "peak_force_n": float(mag.max()), "zero_share": float(zero.mean()),
            "rate_mean": mean(dmean), "jerk_mean": mean(jerk),
            "rate_contact": mean(dmean, c1), "jerk_contact": mean(jerk, c2),
            "rate_p50": float(np.percentile(dmean, 50)),
            "rate_p99": float(np.percentile(dmean, 99))}


def regime_by_activity(traces: list[Trace]) -> dict[str, dict]:
    groups: dict[str, list[Trace]] = {}
    for t in traces:
        groups.setdefault(t.activity, []).append(t)
    return {a: regime(ts) for a, ts in groups.items()}
