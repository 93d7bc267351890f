"""The selection score: what the model is trained for, measured on the selection split.

A window of the selection split is rolled out H steps free-running (the receiver's own
estimates fed back, as in a burst of H losses: the operator states keep arriving) and step h's
squared error weighs ``w_h`` (:func:`~xhap.training.loss.horizon_weights`, the training loss's
weights). With H = 1 the score is the one-step MSE. The same score ranks epochs, the starting
point, and the base receivers of ``train.base = "auto"``.
"""

from __future__ import annotations

import numpy as np
import torch

from ..estimators.base import INFERENCE_BATCH
from ..windows import WindowSet


def rollout_errors(predict, ws: WindowSet, idx: np.ndarray,
                   batch: int = INFERENCE_BATCH) -> np.ndarray:
    """Per-step MSE [H] (N^2) of free-running rollouts of ``predict`` (force [B, L, 3],
    operator [B, L, 6] -> [B, 3], numpy) from the windows ``idx`` of ``ws``."""
    L, H = ws.L, ws.H
    se, n = np.zeros(H), 0
    for i in range(0, idx.size, batch):
        xt, xo, y = ws.gather(idx[i:i + batch])
        window = xt
        for h in range(H):
            p = np.asarray(predict(window, xo[:, h:h + L]), np.float32)
            se[h] += float(((p.astype(np.float64) - y[:, h]) ** 2).sum())
            if h + 1 < H:
                window = np.concatenate([window[:, 1:], p[:, None]], axis=1)
        n += xt.shape[0] * 3
    return se / max(n, 1)


def module_predict(module):
    """``predict`` for a torch module in eval / inference mode, on the module's device."""
    module.eval()
    dev = next(module.parameters()).device

    def predict(f, o):
        with torch.inference_mode():
            return module(torch.from_numpy(np.ascontiguousarray(f)).to(dev),
                          torch.from_numpy(np.ascontiguousarray(o)).to(dev)).cpu().numpy()

    return predict


def score(errors: np.ndarray, weights: np.ndarray | None) -> float:
    """The weighted rollout MSE (the one-step MSE for H = 1 or no weights)."""
    if weights is None or errors.size == 1:
        return float(errors.mean())
    return float((errors * np.asarray(weights, np.float64)).sum())
