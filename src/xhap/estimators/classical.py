"""Classical receivers, the honest floor for the learned estimators.

* ``zoh``: zero-order hold, repeat the last received force (what an IEEE 1918.1.1 receiver
  does with a missing sample).
* ``linear``: linear extrapolation from the last two forces, 2 f[t-1] - f[t-2].
* ``ridge``: ridge regression of the force change f[t] - f[t-1] on the standardised window
  (L forces and L operator states, flattened), fitted in closed form on the training windows.
"""

from __future__ import annotations

import numpy as np

from .receiver import FittedReceiver, FixedReceiver
from .spec import FittedSpec, FixedSpec


class ZeroOrderHold(FixedReceiver):
    is_hold = True          # its own hand-over in a burst (xhap.handover)

    def predict(self, force, operator):
        # a copy, never a view of the caller's window (callers push the result back into it)
        return np.array(force[:, -1], dtype=np.float32)


class LinearExtrapolation(FixedReceiver):
    def predict(self, force, operator):
        f = np.asarray(force, dtype=np.float32)
        if f.shape[1] < 2:
            return f[:, -1].copy()
        return 2 * f[:, -1] - f[:, -2]


class Ridge(FittedReceiver):
    """y - f[t-1] = standardised features @ W_ + b_; ``alpha`` is the L2 penalty."""

    def __init__(self, window: int = 20, alpha: float = 1.0):
        self.window, self.alpha = int(window), float(alpha)
        self.mean_ = self.std_ = self.W_ = self.b_ = None
        self.manifest: dict = {}

    @classmethod
    def from_manifest(cls, manifest: dict) -> Ridge:
        return cls(int(manifest["window"]), float(manifest.get("alpha", 1.0)))

    def hyper(self) -> dict:
        return {"alpha": self.alpha}

    @staticmethod
    def count(window: int) -> int:
        """W over the L*3 + 3 + L*6 features for 3 outputs, and b."""
        return (window * 9 + 3) * 3 + 3

    @staticmethod
    def _features(force, operator):
        f = np.asarray(force, dtype=np.float64)
        o = np.asarray(operator, dtype=np.float64)
        rel = f - f[:, -1:, :]                 # history relative to the last force
        n = f.shape[0]                         # explicit sizes: 0 windows give 0 rows
        return np.concatenate([rel.reshape(n, f.shape[1] * f.shape[2]), f[:, -1],
                               o.reshape(n, o.shape[1] * o.shape[2])], axis=1)

    def fit_arrays(self, force, operator, y) -> Ridge:
        X = self._features(force, operator)
        self.mean_ = X.mean(0)
        self.std_ = np.maximum(X.std(0), 1e-9)
        Z = (X - self.mean_) / self.std_
        t = np.asarray(y, dtype=np.float64) - np.asarray(force[:, -1], dtype=np.float64)
        self.b_ = t.mean(0)
        A = Z.T @ Z + self.alpha * np.eye(Z.shape[1])
        self.W_ = np.linalg.solve(A, Z.T @ (t - self.b_))
        return self

    def predict(self, force, operator):
        if self.W_ is None:
            raise RuntimeError("ridge estimator is not fitted")
        Z = (self._features(force, operator) - self.mean_) / self.std_
        return (np.asarray(force[:, -1], np.float64) + Z @ self.W_ + self.b_).astype(np.float32)

    def num_params(self) -> int:
        return 0 if self.W_ is None else int(self.W_.size + self.b_.size)

    def state(self) -> dict[str, np.ndarray]:
        """The weights file's tensors (their names as shipped)."""
        return {"mean": self.mean_, "std": self.std_, "W": self.W_, "b": self.b_}

    def load_state(self, st: dict[str, np.ndarray]) -> Ridge:
        self.mean_, self.std_, self.W_, self.b_ = (np.asarray(st[k], np.float64)
                                                   for k in ("mean", "std", "W", "b"))
        return self


ZOH = FixedSpec("zoh", "zero-order hold (IEEE 1918.1.1 receiver)", ("numpy",),
                factory=ZeroOrderHold)
LINEAR = FixedSpec("linear", "linear extrapolation of the last two forces", ("numpy",),
                   factory=LinearExtrapolation)
RIDGE = FittedSpec("ridge", "ridge regression on the window", ("numpy",), cls=Ridge,
                   config_keys={"alpha": "ridge_alpha"})
