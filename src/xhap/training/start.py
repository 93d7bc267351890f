"""Where a learned model's training starts: the receiver its output is added to (``train.base``)
and its first weights (``train.init``). Both are chosen from the training and selection splits
only; the reported (test) split is never read here.

* base ``auto``: fit ridge on the training windows and keep whichever of ridge and the
  zero-order hold has the lower selection score (.selection) on the selection windows; the
  model then starts as that receiver (a zero correction,
  :func:`~xhap.estimators.base.zero_correction`).
* init ``auto``: the shipped pretrained weights (``xhap/weights/pretrained/NAME``, made by
  ``scripts/pretrain.py``) when the training split holds under
  :data:`~xhap.config.PRETRAINED_BELOW_MIN` minutes of recordings and the weights fit (same
  window, output and base), else random init ("scratch"). Only the core is taken over: the
  normaliser and a ridge base are always this dataset's own. (No pretrained weights ship
  today, so ``auto`` trains from scratch and says why in the manifest.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import PRETRAINED_BELOW_MIN, Config
from ..errors import XhapError
from ..estimators import weights as W
from ..estimators.spec import WEIGHTS_DIR
from ..windows import Split, WindowSet
from .fit import fit

PRETRAINED_DIR = WEIGHTS_DIR / "pretrained"


@dataclass
class Start:
    base: str                      # "none" | "zoh" | "ridge"
    ridge: object | None           # the fitted ridge of a ridge base
    init: str                      # "scratch" | "pretrained"
    pretrained: Path | None = None
    record: dict = field(default_factory=dict)   # what was chosen and why (manifest "start")


def pretrained_path(name: str) -> Path:
    return PRETRAINED_DIR / f"{name}.safetensors"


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


def training_minutes(split: Split) -> float:
    return sum(len(t) / float(t.meta.get("rate_hz", 1000.0)) for t in split.train) / 60.0


def choose_init(name: str, cfg: Config, split: Split, base: str) -> tuple[str, Path | None, str]:
    """(init, pretrained weights or None, reason) for ``train.init``."""
    tc = cfg.train
    if tc.init == "scratch":
        return "scratch", None, "train.init = scratch"
    p = pretrained_path(name)
    why = fits(p, name, cfg.data.window, tc.output, base)
    if tc.init == "pretrained":
        if why:
            raise XhapError(f"train.init = pretrained: {why}")
        return "pretrained", p, "train.init = pretrained"
    minutes = training_minutes(split)
    if minutes >= PRETRAINED_BELOW_MIN:
        return "scratch", None, (f"{minutes:.0f} min of training recordings (pretrained "
                                 f"below {PRETRAINED_BELOW_MIN:g})")
    if why:
        return "scratch", None, why
    return "pretrained", p, f"{minutes:.1f} min of training recordings"


def fits(path: Path, name: str, window: int, output: str, base: str) -> str:
    """'' if the pretrained weights at ``path`` can start this model, else why not."""
    if not path.exists():
        return f"no pretrained weights for {name!r} ({path})"
    _, man = W.read(path)
    want = {"model": name, "window": window, "output": output, "base": base}
    for k, v in want.items():
        if man.get(k) != v:
            return f"pretrained {name} has {k} {man.get(k)!r}, this training {v!r}"
    return ""


def load_core(module, path: Path) -> None:
    """The pretrained core's weights into ``module.core`` (normaliser and base stay)."""
    tensors, _ = W.read(path)
    core = {k[5:]: v for k, v in tensors.items() if k.startswith("core.")}
    W.load_state(module.core, core, path)
