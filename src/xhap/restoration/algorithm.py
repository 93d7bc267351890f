"""Algorithm 2, sample by sample: the reference that the batched engine must equal."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..handover import of
from ..metrics import restored_share

MODES = ("paper", "deployable")


@dataclass
class RestorationResult:
    total: int
    lost: int
    restored: int
    stream: np.ndarray | None = None     # [n, 3] what the operator side renders

    @property
    def effective_plr(self) -> float:
        return (self.lost - self.restored) / max(1, self.total)

    @property
    def restoration_rate(self) -> float:
        return restored_share(self.restored, self.lost)

    def to_dict(self) -> dict:
        return {"total": self.total, "lost": self.lost, "restored": self.restored,
                "effective_plr": self.effective_plr, "restoration_rate": self.restoration_rate}


def restore_loop(force: np.ndarray, operator: np.ndarray, lost: np.ndarray, estimator, L: int,
                 threshold: float, mode: str = "paper", handover=None) -> RestorationResult:
    """Paper Algorithm 2 over one stream.

    force [n, 3] (truth), operator [n, 6] (always available), lost [n] bool. The estimator gets
    the buffer's last L forces and the operator states t-L+1 .. t. ``handover``
    (:mod:`.handover`; None: the estimator's own) decides what is shown and scored; the buffer
    keeps the estimator's own values (paper mode: its estimate if that is within the
    threshold, else zero), what it would push without one.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}")
    ho = of(estimator) if handover is None else handover
    buf: deque = deque(maxlen=L)
    filled = False
    n_lost = restored = run = 0
    hold = None                             # the last force received
    stream = np.zeros_like(force, dtype=np.float64)
    for i in range(force.shape[0]):
        if not lost[i]:
            buf.append(force[i])
            stream[i] = force[i]
            hold, run = force[i], 0
            if len(buf) == L:
                filled = True
            continue
        n_lost += 1
        run += 1
        if not filled:
            buf.append(np.zeros(3))
            continue
        window = np.asarray(buf, dtype=np.float32)[None]
        est = estimator.predict(window, operator[i - L + 1:i + 1][None].astype(np.float32))[0]
        shown = ho.show1(est, hold, run)
        err = float(np.mean(np.abs(shown.astype(np.float64) - force[i])))
        ok = err <= threshold
        restored += ok
        own = ok if shown is est else (
            float(np.mean(np.abs(est.astype(np.float64) - force[i]))) <= threshold)
        push = est if (own or mode == "deployable") else np.zeros(3)
        buf.append(np.asarray(push, dtype=np.float64))
        stream[i] = shown if (ok or mode == "deployable") else np.zeros(3)
    return RestorationResult(force.shape[0], n_lost, restored, stream)
