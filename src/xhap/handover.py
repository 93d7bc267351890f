"""Hand-over in a burst: from the receiver's prediction to the hold after n consecutive losses.

No receiver knows when to stop extrapolating: on one world a learned receiver restores twice
the hold's share ten samples into a burst, on another the hold is ahead from the first loss.
The k-th loss of a run (k = 1: the first after a received packet) shows

    shown_k = (1 - w_k) * pred_k + w_k * hold,   w_k = 0 for k <= n, min(1, (k - n) / m) after

(m = 0: w = 1 from loss n + 1 on), ``hold`` the last force received before the run. The
receiver's window keeps its own predictions (what it pushes without a hand-over): the hand-over
changes what is shown, never what the receiver predicts. Why: a candidate's shown values are
then a function of one rollout, so each candidate is scored on the selection split on exactly
what it would show, and "never worse than the hold" holds there by construction (the
candidate n = 0, m = 0 is the hold itself); every restoring path adds the same one line.

``restoration.handover``: ``"none"`` (the receiver alone: today's numbers), an integer n (with
``restoration.handover_blend`` m), or ``"auto"`` (the default: n and m chosen per receiver on
the selection split by :func:`choose`, recorded in the weights' manifest, or for a receiver
without weights in the weights folder's ``handover.json``, and in the C bundle).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# the candidates of "auto": hand over after n losses, over m samples
CANDIDATE_N = (40, 30, 25, 20, 15, 12, 10, 8, 6, 5, 4, 3, 2, 1, 0)
CANDIDATE_M = (20, 10, 5, 2, 0)
HORIZON = 50        # the selection scores the losses 1..HORIZON of each burst
STRIDE = 100        # a burst from every STRIDE-th selection window
THRESHOLD = 0.05    # N: Table II's restoration criterion (xhap.metrics.TABLE_THRESHOLDS)
FILE = "handover.json"


@dataclass(frozen=True)
class Handover:
    """Hand over after ``n`` consecutive losses (None: never), blending over ``m`` samples."""

    n: int | None = None
    m: int = 0

    def __post_init__(self):
        if self.n is not None and (int(self.n) != self.n or self.n < 0):
            raise ValueError(f"hand-over n must be an integer >= 0 or None, got {self.n!r}")
        if int(self.m) != self.m or self.m < 0:
            raise ValueError(f"hand-over m must be an integer >= 0, got {self.m!r}")

    @property
    def active(self) -> bool:
        return self.n is not None

    def weight(self, k) -> np.ndarray:
        """w_k for the burst positions ``k`` (1-based; any shape), float64."""
        k = np.asarray(k, np.float64)
        if self.n is None:
            return np.zeros(k.shape)
        if self.m == 0:
            return (k > self.n).astype(np.float64)
        return np.clip((k - self.n) / self.m, 0.0, 1.0)

    def show(self, pred: np.ndarray, hold: np.ndarray, k) -> np.ndarray:
        """What is shown: ``pred`` [..., 3] at burst positions ``k`` [...], ``hold`` [..., 3]
        (the last force received). Exactly ``pred`` where w = 0 and ``hold`` where w = 1; in
        between the blend in float64, rounded to ``pred``'s dtype (as libxhap computes it)."""
        if self.n is None:
            return pred
        pred = np.asarray(pred)
        hold = np.broadcast_to(np.asarray(hold, pred.dtype), pred.shape)
        w = self.weight(k)[..., None]
        mix = ((1.0 - w) * pred.astype(np.float64) + w * hold.astype(np.float64))
        out = np.where(w == 0.0, pred, np.where(w == 1.0, hold, mix.astype(pred.dtype)))
        return out.astype(pred.dtype, copy=False)

    def show1(self, pred, hold, k: int):
        """:meth:`show` for one sample (the streaming paths): the same numbers."""
        if self.n is None or k <= self.n:
            return pred
        if self.m == 0 or k - self.n >= self.m:
            return np.array(hold, dtype=np.asarray(pred).dtype)
        w = (k - self.n) / self.m
        p = np.asarray(pred)
        h = np.asarray(hold, p.dtype).astype(np.float64)     # rounded as show() rounds it
        return ((1.0 - w) * p.astype(np.float64) + w * h).astype(p.dtype)

    def to_dict(self) -> dict:
        return {"n": self.n, "m": self.m}

    @classmethod
    def from_dict(cls, d: dict) -> Handover:
        return cls(d.get("n"), int(d.get("m", 0)))

    def __str__(self) -> str:
        if self.n is None:
            return "none"
        return f"after {self.n}" + (f", blended over {self.m}" if self.m else "")


NONE = Handover()


def _counts(shown: np.ndarray, y: np.ndarray, threshold: float):
    """(restored count [H], squared error sum [H]) of shown [N, H, 3] against y."""
    d = shown.astype(np.float64) - y
    ok = np.abs(d).mean(axis=2) <= threshold
    return ok.sum(axis=0), (d ** 2).sum(axis=(0, 2))


def choose(pred: np.ndarray, hold: np.ndarray, y: np.ndarray,
           threshold: float = THRESHOLD) -> tuple[Handover, dict]:
    """The hand-over of one receiver from its rollouts ``pred`` [N, H, 3] over N bursts of H
    losses on the selection split, the last force received before each ``hold`` [N, 3] and the
    truth ``y`` [N, H, 3]. Among the candidates that restore at least the hold's count at
    every horizon 1..H (the hold itself, n = 0 and m = 0, always does), the one with the most
    restored over all horizons, then the lowest squared error; ties go to the least hand-over
    (none, then the latest n, then the longest blend). Returns (the choice, a record: the
    criterion and the restored shares per horizon of the choice, the receiver and the hold)."""
    N, H, _ = pred.shape
    k = np.arange(1, H + 1)[None, :]
    hold_b = np.broadcast_to(np.asarray(hold, pred.dtype)[:, None], pred.shape)
    floor, _ = _counts(hold_b, y, threshold)
    best = None
    cands = [NONE] + [Handover(n, m) for n in CANDIDATE_N if n < H for m in CANDIDATE_M]
    for c in cands:
        ok, se = _counts(c.show(pred, hold_b, k), y, threshold)
        if np.any(ok < floor):
            continue
        key = (int(ok.sum()), -float(se.sum()))
        if best is None or key > best[0]:
            best = (key, c, ok)
    _, choice, ok = best
    raw, _ = _counts(pred, y, threshold)
    return choice, {**choice.to_dict(), "threshold_n": threshold, "horizon": H, "bursts": N,
                    "restored": (ok / N).tolist(), "receiver": (raw / N).tolist(),
                    "hold": (floor / N).tolist()}


def recorded(est, name: str, folder: Path | None) -> Handover | None:
    """The "auto" choice recorded for ``est``: its manifest's ``handover``, else the entry
    ``name`` of ``folder/handover.json`` (receivers without weights); None if neither has one."""
    man = getattr(est, "manifest", None) or {}
    if "handover" in man:
        return Handover.from_dict(man["handover"])
    if folder is not None and (Path(folder) / FILE).is_file():
        table = json.loads((Path(folder) / FILE).read_text()).get("receivers", {})
        if name in table:
            return Handover.from_dict(table[name])
    return None


def resolve(setting, blend: int, est, name: str, folder: Path | None) -> tuple[Handover, str]:
    """(the hand-over of ``restoration.handover = setting``, a warning or ""). ``auto``
    without a recorded choice hands over never, with a warning naming the fix."""
    if setting == "none":
        return NONE, ""
    if setting != "auto":
        return Handover(int(setting), int(blend)), ""
    if getattr(type(est), "is_hold", False):     # the hold is its own hand-over
        return NONE, ""
    h = recorded(est, name, folder)
    if h is None:
        return NONE, (f"{name}: no hand-over chosen for these weights (restoration.handover = "
                      f"auto): none used; xhap train chooses it")
    return h, ""


def attach(est, handover: Handover):
    """``est`` with its hand-over (``est.handover``, read by every restoring path)."""
    est.handover = handover
    return est


def of(est) -> Handover:
    """The hand-over a restoring path applies for ``est`` (none unless attached)."""
    return getattr(est, "handover", None) or NONE
