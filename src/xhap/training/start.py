"""Where a learned model's training starts: the receiver its output is added to
(``train.base``), chosen from the training and selection splits only; the reported (test)
split is never read here. The learned weights always start from random init, the output
layer zeroed for a delta output, so the model starts as its base receiver.

* base ``auto``: fit ridge on the training windows and keep whichever of ridge and the
  zero-order hold has the lower selection score (.selection) on the selection windows; the
  model then starts as that receiver (a zero correction,
  :func:`~xhap.estimators.base.zero_correction`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..errors import XhapError
from ..windows import Split, WindowSet
from .fit import fit


@dataclass
class Start:
    base: str                      # "none" | "zoh" | "ridge"
    ridge: object | None           # the fitted ridge of a ridge base
    record: dict = field(default_factory=dict)   # what was chosen and why (manifest "start")


def choose_base(split: Split, cfg: Config, val_ws: WindowSet, val_idx: np.ndarray,
                weights=None):
    """(base, fitted ridge or None, record) for ``train.base`` / ``train.output``; ``auto``
    ranks ridge and the hold by the selection score (:mod:`.selection`) on ``val_ws``."""
    from .selection import rollout_errors, score

    tc = cfg.train
    if tc.output == "absolute":
        if tc.base not in ("auto", "none"):
            raise XhapError(f"train.output = absolute predicts the force itself; it takes "
                            f"train.base = none, not {tc.base!r}")
        return "none", None, {"base": "none"}
    if tc.base == "none":
        raise XhapError("train.output = delta needs a base receiver (train.base = zoh, ridge "
                        "or auto)")
    if tc.base == "zoh":
        return "zoh", None, {"base": "zoh"}
    ridge = fit("ridge", split, cfg)
    if tc.base == "ridge":
        return "ridge", ridge, {"base": "ridge"}
    scores = {n: score(rollout_errors(p, val_ws, val_idx), weights)
              for n, p in (("ridge", ridge.predict), ("zoh", lambda f, o: f[:, -1]))}
    base = min(scores, key=scores.get)
    return base, (ridge if base == "ridge" else None), {"base": base, "by": "selection score",
                                                         "selection_score": scores}
