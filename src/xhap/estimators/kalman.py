"""A constant-velocity Kalman filter on the force, the classical predictor a haptics engineer
reaches for after the hold.

Per axis, state x = [f, f'] (force and its change per sample), one sample per step::

    x_t = A x_{t-1} + w,  A = [[1, 1], [0, 1]],  w ~ N(0, q G G^T),  G = [1/2, 1]^T
    y_t = H x_t + v,      H = [1, 0],            v ~ N(0, r)

(the discrete white-noise-acceleration model). The filter runs over the window's L forces from
a diffuse prior and predicts the next force, H A x_{t-1|t-1}. The gains do not depend on the
data, so they are computed once per (window, q / r) and the filter is one linear recursion over
a batch. Fitting (``fit``) picks q / r on the training windows: the ratio with the lowest
one-step MSE on a log grid (the prediction depends on q and r only through their ratio).
"""

from __future__ import annotations

import numpy as np

from .receiver import FittedReceiver
from .spec import FittedSpec

A = np.array([[1.0, 1.0], [0.0, 1.0]])
G = np.array([[0.5], [1.0]])
RATIOS = np.logspace(-8, 2, 41)          # q / r searched when fitting
P0 = 1e6                                 # diffuse prior variance (in units of r)


def gains(L: int, ratio: float) -> np.ndarray:
    """[L, 2] Kalman gains of the L updates (r = 1, q = ratio), from a diffuse prior."""
    Q = ratio * (G @ G.T)
    P = np.eye(2) * P0
    out = np.empty((L, 2))
    for k in range(L):
        if k:
            P = A @ P @ A.T + Q           # predict (the first sample updates the prior)
        S = P[0, 0] + 1.0
        K = P[:, 0] / S
        out[k] = K
        P = P - np.outer(K, P[0, :])
    return out


def predict_window(force: np.ndarray, K: np.ndarray) -> np.ndarray:
    """force [B, L, 3] -> the filter's one-step prediction [B, 3] with gains K [L, 2]."""
    f = np.asarray(force, np.float64)
    B, L, _ = f.shape
    x0 = np.zeros((B, 3))                 # force estimate
    x1 = np.zeros((B, 3))                 # change per sample
    for k in range(L):
        if k:
            x0, x1 = x0 + x1, x1          # predict
        e = f[:, k] - x0
        x0 = x0 + K[k, 0] * e
        x1 = x1 + K[k, 1] * e
    return x0 + x1


class Kalman(FittedReceiver):
    """``ratio``: q / r, or None (default) to pick it on the training windows (``ratio_``)."""

    def __init__(self, window: int = 20, ratio: float | None = None):
        self.window = int(window)
        self.ratio = None if ratio is None else float(ratio)
        self.manifest: dict = {}
        self.ratio_ = self.gains_ = None
        if self.ratio is not None:            # nothing to fit: the gains follow from it
            self.ratio_, self.gains_ = self.ratio, gains(self.window, self.ratio)

    @classmethod
    def from_manifest(cls, manifest: dict) -> Kalman:
        k = cls(int(manifest["window"]))
        k.ratio_ = float(manifest.get("ratio", 1e-3))
        return k

    def fit_arrays(self, force, operator, y) -> Kalman:
        """The given ``ratio``, or the q / r of the grid with the lowest one-step MSE on
        these windows."""
        if self.ratio is None:
            y = np.asarray(y, np.float64)
            mse = [float(((predict_window(force, gains(self.window, q)) - y) ** 2).mean())
                   for q in RATIOS]
            self.ratio_ = float(RATIOS[int(np.argmin(mse))])
        else:
            self.ratio_ = self.ratio
        self.gains_ = gains(self.window, self.ratio_)
        return self

    def predict(self, force, operator):
        if self.gains_ is None:
            raise RuntimeError("kalman estimator is not fitted")
        if np.shape(force)[1] != self.window:
            raise ValueError(f"kalman was fitted with window {self.window}")
        return predict_window(force, self.gains_).astype(np.float32)

    def num_params(self) -> int:
        return 2                          # q and r (they act through their ratio)

    def hyper(self) -> dict:
        return {"ratio": self.ratio_}

    def state(self) -> dict[str, np.ndarray]:
        return {"gains": self.gains_}

    def load_state(self, st: dict[str, np.ndarray]) -> Kalman:
        K = np.asarray(st["gains"], np.float64)
        if K.shape != (self.window, 2):
            raise KeyError("gains")
        self.gains_ = K
        return self

    @staticmethod
    def count(window: int) -> int:
        return 2


SPEC = FittedSpec("kalman", "constant-velocity Kalman filter on the force (q/r "
                  "fitted)", ("numpy",), cls=Kalman)
