"""What a closed-loop run did to the human in the loop, beside the lossless loop (docs/loop.md).

Every figure is computed over the enabled part of the session (motors on, ``t_on_s`` to
``t_off_s``) from the arrays of :class:`~.run.LoopRun`:

* ``energy``: ``generated_j`` = -min(0, min_t E(t)) of the channel energy E, and as a share of
  the energy exchanged at the operator port (sum of |felt . vel| dt);
* ``transparency``: the felt force minus the far side's force of one delay earlier, saturated
  as the device shows it (what a perfect link would show): RMS, p99 of its norm, and the RMS in
  contact (the far side in contact one delay earlier);
* ``jnd_inside``: the share of the contact time in which the felt force is within the force
  JND (|F - F0| <= k_jnd |F0| + a, the codec's rule, :func:`xhap.codec.metrics.outside_jnd`)
  of F0, the far side's force one delay earlier as a perfect link shows it;
  ``outage_ms_p99``: the 99th percentile of the runs outside it (ms); the same against the
  lossless loop's felt force, tick by tick (``_lossless``; see :func:`compare`);
* ``contact_breaks``: contacts that end (the far side's flag falls to free), and
  ``contact_losses``: how many more than in the lossless loop;
* ``oscillation_5_30hz``: the felt force's power in 5-30 Hz (N^2, Welch), and beyond the
  lossless loop's;
* ``packets``: sent and lost per direction;
* ``task``: the activity's outcome beside the lossless loop's (:func:`task`).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from ..codec.metrics import outside_jnd


def _enabled(run) -> np.ndarray:
    t = run.t
    on, off = run.meta.get("t_on_s", t[0]), run.meta.get("t_off_s", t[-1] + 1)
    return (t >= on) & (t < off)


def _delayed(run) -> np.ndarray:
    """The far side's force of one delay earlier, saturated: a perfect link's display."""
    d, fmax, n = run.delay, run.meta["device_max_force_n"], run.t.size
    f = run.force[:n - d]
    norm = np.linalg.norm(f, axis=1)
    scale = np.where(norm > fmax, fmax / np.where(norm > 0, norm, 1.0), 1.0)
    out = np.zeros_like(run.force)
    out[d:] = f * scale[:, None]
    return out


def _runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in ``mask``."""
    if not mask.any():
        return np.zeros(0, int)
    x = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(x == -1) - np.flatnonzero(x == 1)


def _band_power(f: np.ndarray, rate: float, lo: float = 5.0, hi: float = 30.0) -> float:
    if f.shape[0] < 256:
        return 0.0
    fr, p = welch(f, fs=rate, nperseg=1024 if f.shape[0] >= 1024 else 256, axis=0)
    band = (fr >= lo) & (fr <= hi)
    return float(np.trapezoid(p[band].sum(axis=1), fr[band]))


def own(run) -> dict:
    """The figures of one run that need no reference."""
    on = _enabled(run)
    dt = float(run.t[1] - run.t[0])
    e = run.channel_energy_j
    exchanged = float(np.abs((run.felt * run.vel_port).sum(1))[on].sum() * dt)
    gen = float(max(0.0, -e.min())) if e.size else 0.0   # never -0.0
    err = np.linalg.norm(run.felt - _delayed(run), axis=1)[on]
    d = run.delay
    contact_before = np.zeros(run.t.size, bool)
    contact_before[d:] = run.contact[:run.t.size - d] > 0
    c_on = contact_before[on]
    falls = int(((run.contact[:-1] > 0) & (run.contact[1:] == 0))[on[1:]].sum())
    return {"energy": {"generated_j": gen, "exchanged_j": exchanged,
                       "generated_share": gen / exchanged if exchanged > 0 else 0.0,
                       "final_j": float(e[-1]) if e.size else 0.0},
            "transparency": {"rms_n": float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0,
                             "p99_n": float(np.percentile(err, 99)) if err.size else 0.0,
                             "contact_rms_n": float(np.sqrt(np.mean(err[c_on] ** 2)))
                             if c_on.any() else 0.0},
            "contact_breaks": falls,
            "oscillation_5_30hz": _band_power(run.felt[on], 1.0 / dt),
            "packets": {"sent": int(run.t.size - run.delay if run.sent_backward is None
                                    else run.sent_backward.sum()),
                        "sent_forward": int(run.t.size),
                        "lost_backward": int(run.lost_backward.sum()),
                        "lost_forward": int(run.lost_forward.sum())}}


def _outages(out: np.ndarray, mask: np.ndarray, dt_ms: float):
    """(share of ``mask`` inside, p99 and longest of the runs outside in ms) of a per-tick
    ``out``; the share is None without any tick in ``mask`` (no contact: nothing judged)."""
    out = out & mask
    runs = _runs(out)
    return (float(1.0 - out.sum() / mask.sum()) if mask.any() else None,
            float(np.percentile(runs, 99) * dt_ms) if runs.size else 0.0,
            float(runs.max() * dt_ms) if runs.size else 0.0)


def compare(run, ref, k_jnd: float = 0.1, a_n: float = 0.02) -> dict:
    """The figures of ``run`` beside those of ``ref`` (the lossless loop: same session, delay
    and seed), with the keys of the ``xhap loop run --json`` output.

    The JND figures have two readings (docs/loop.md, "Two references for the JND"):
    ``jnd_inside`` / ``outage_ms_p99`` judge the felt force against what a perfect link would
    have shown at that tick, the far side's own force one delay earlier (the link's error
    alone, over the run's own contact time: the default); ``jnd_inside_lossless`` /
    ``outage_ms_p99_lossless`` against the lossless loop's felt force tick by tick (over its
    contact time), which also counts every way the two loops' trajectories part after a
    loss."""
    mine, base = own(run), own(ref)
    dt_ms = float(run.t[1] - run.t[0]) * 1e3
    on = _enabled(run)
    d = run.delay
    contact = np.zeros(run.t.size, bool)
    contact[d:] = run.contact[:run.t.size - d] > 0
    inside, p99, longest = _outages(outside_jnd(run.felt, _delayed(run), k_jnd, a_n),
                                    contact & on, dt_ms)
    c0 = np.zeros(ref.t.size, bool)      # the lossless loop's far side in contact one delay
    c0[ref.delay:] = ref.contact[:ref.t.size - ref.delay] > 0      # earlier (as it is felt)
    inside0, p990, _ = _outages(outside_jnd(run.felt, ref.felt, k_jnd, a_n),
                                c0 & _enabled(ref), dt_ms)
    return {**mine,
            "jnd_inside": inside, "outage_ms_p99": p99, "outage_ms_max": longest,
            "jnd_inside_lossless": inside0, "outage_ms_p99_lossless": p990,
            "contact_losses": max(0, mine["contact_breaks"] - base["contact_breaks"]),
            "oscillation_beyond_lossless": mine["oscillation_5_30hz"]
            - base["oscillation_5_30hz"],
            "task": task(run, ref),
            "lossless": base}


HOLD_MIN_S = 0.3       # a contact of the lossless loop this long in push-and-hold is a hold
STRIKE_MIN_S = 0.005   # a contact this long is a strike landed


def _contact_runs(contact: np.ndarray, on: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of the runs of contact within the enabled part."""
    m = np.concatenate([[0], ((contact > 0) & on).astype(np.int8), [0]])
    x = np.diff(m)
    return list(zip(np.flatnonzero(x == 1).tolist(), np.flatnonzero(x == -1).tolist()))


def task(run, ref) -> dict:
    """The activity's task outcome, beside the lossless loop's (docs/loop.md, "Task
    outcomes"): push-and-hold, the share of the lossless loop's holds (its contacts of at least
    0.3 s, without their first and last fifth: the approach and the release) in which the far
    side's force stays within +-10 % of the lossless loop's, tick by tick; the box push, the
    box's displacement over the session against the lossless loop's; the taps, the strikes
    landed (contacts of at least 5 ms); the free interaction, the time in contact. A figure
    whose lossless reference is empty (no hold, a box that did not move) is None."""
    a = run.meta.get("activity", "")
    on = _enabled(ref)
    dt = float(run.t[1] - run.t[0])
    if a.endswith("push_hold"):
        mask = np.zeros(run.t.size, bool)
        for s, e in _contact_runs(ref.contact, on):
            if (e - s) * dt >= HOLD_MIN_S:
                cut = (e - s) // 5
                mask[s + cut:e - cut] = True
        f = np.linalg.norm(run.force, axis=1)[mask]
        f0 = np.linalg.norm(ref.force, axis=1)[mask]
        inside = np.abs(f - f0) <= 0.1 * f0
        return {"kind": "hold", "hold_s": float(mask.sum() * dt),
                "within_10pct": float(inside.mean()) if inside.size else None}
    if a == "dyn_push" and run.box is not None and ref.box is not None:
        idx = np.flatnonzero(on)
        def moved(r):
            b = r.box[idx]
            return float(b[-1] - b[0]) if b.size and np.isfinite(b).all() else 0.0
        got, want = moved(run), moved(ref)
        return {"kind": "push", "box_displacement_m": got, "lossless_m": want,
                "ratio": got / want if abs(want) > 1e-6 else None}   # a box that stayed
    if a.endswith("tap"):
        def strikes(r):
            return sum(1 for s, e in _contact_runs(r.contact, on) if (e - s) * dt >= STRIKE_MIN_S)
        return {"kind": "taps", "strikes": strikes(run), "lossless": strikes(ref)}
    return {"kind": "contact", "contact_s": float(((run.contact > 0) & on).sum() * dt),
            "lossless_s": float(((ref.contact > 0) & on).sum() * dt)}
