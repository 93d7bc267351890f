"""Closed-form fits of the "fitted" receivers (ridge, kalman) on the training windows."""

from __future__ import annotations

from ..config import Config
from ..errors import XhapError
from ..estimators import get
from ..windows import Split


def fit(name: str, split: Split, cfg: Config, max_windows: int = 200_000):
    """Fit a closed-form ("fitted") estimator on (a seeded subsample of) the training windows
    of length ``data.window``."""
    spec = get(name)
    if spec.kind != "fitted":
        raise XhapError(f"model {name!r} is {spec.kind}, not fitted in closed form")
    return spec.build(cfg.data.window, cfg.train).fit(split, seed=cfg.seed,
                                                      max_windows=max_windows)
