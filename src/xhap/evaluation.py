"""Evaluate estimators on the validation windows of a split (paper Table II accuracy).

Each estimator is fed windows of its own length (its weights' window, or ``default_window`` for
the receivers that take any); all of them are scored on the same targets, so a table that mixes
windows still compares like with like.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .estimators.spec import window_of
from .metrics import by_activity
from .windows import Split, WindowSet

VAL_STRIDE = 10  # every 10th validation window: 50,000 windows for the default dataset


@dataclass
class Windows:
    force: np.ndarray      # [N, L, 3]
    operator: np.ndarray   # [N, L, 6]
    target: np.ndarray     # [N, 3]
    activity: np.ndarray   # [N] str

    @property
    def L(self) -> int:
        return int(self.force.shape[1])

    def last(self, L: int) -> Windows:
        """The same targets with only the last ``L`` steps of each window (L <= self.L)."""
        if L > self.L:
            raise ValueError(f"windows of {self.L} cannot feed an estimator of window {L}")
        return Windows(self.force[:, -L:], self.operator[:, -L:], self.target, self.activity)


def default_split(cfg: Config, progress=None) -> Split:
    """The split of the configured dataset (``data.source``; empty: the built-in one)."""
    from .datasets import open_dataset

    return open_dataset(cfg, progress=progress).split


def windows_of(traces, L: int, stride: int = 1) -> Windows:
    ws = WindowSet(traces, L, 1, stride=stride)
    xt, xo, y = ws.gather(np.arange(len(ws)))
    return Windows(xt, xo, y[:, 0], ws.activity[ws.session])


def windows_for(ests, traces, default_window: int, stride: int = 1) -> Windows:
    """Windows long enough for every estimator in ``ests`` (the longest window among them)."""
    L = max(window_of(e, default_window) for e in ests)
    return windows_of(traces, L, stride)


def predict(est, w: Windows, default_window: int | None = None) -> np.ndarray:
    """``est``'s one-step predictions on ``w``, each fed the window length it was built for."""
    L = window_of(est, default_window or w.L)
    v = w.last(L)
    return est.predict(v.force, v.operator)


def evaluate(est, w: Windows, tau: float = 0.01, default_window: int | None = None) -> dict:
    pred = predict(est, w, default_window)
    out = by_activity(pred, w.target, w.activity, tau)
    out["params"] = est.num_params()
    out["window"] = window_of(est, default_window or w.L)
    return out


def open_estimator(name: str, weights_dir: str | None, ds=None,
                   world: str | None = None) -> tuple[object, list[str]]:
    """``name`` with weights from ``weights_dir/NAME.safetensors`` (else the ones shipped for
    the built-in ``world``), and
    the warnings to print: weights missing from the folder, or trained on other data than
    ``ds`` (a :class:`~xhap.datasets.Dataset`)."""
    from pathlib import Path

    from .datasets import foreign_weights
    from .errors import XhapError
    from .estimators import get

    notes, path = [], None
    if weights_dir and not Path(weights_dir).is_dir():
        raise XhapError(f"{weights_dir}: weights folder not found")
    if weights_dir and get(name).has_weights:
        path = Path(weights_dir) / f"{name}.safetensors"
        if not path.exists():
            notes.append(f"no {path}: {name} uses the shipped weights")
            path = None
    est = get(name).load(path, world)
    w = foreign_weights(name, est, ds) if ds is not None else None
    return est, notes + ([w] if w else [])
