"""What every receiver is, scikit-learn style.

* Hyperparameters are the constructor's keywords, kept as attributes of the same name;
  :meth:`Receiver.get_params` reads them back and :meth:`Receiver.clone` builds an unfitted
  copy from them.
* What a receiver learns from data ends in ``_`` (``Ridge.W_``, ``Kalman.ratio_``); a
  hyperparameter is never overwritten by fitting.
* The kind is the class: :class:`FixedReceiver` (nothing to learn), :class:`FittedReceiver`
  (closed form on the training windows: ``fit(split, *, budget=None, progress=None)``) and the
  learned ones (:class:`~xhap.estimators.base.TorchEstimator`, trained by
  :mod:`xhap.training`). The registry's :class:`~xhap.estimators.spec.Spec` reads the kind
  from the class it builds, so the two cannot disagree.

Every registered receiver passes :func:`xhap.estimators.check.check_receiver`.
"""

from __future__ import annotations

import inspect
from typing import ClassVar

import numpy as np

from ..config import rng_for
from ..windows import WindowSet

KINDS = ("learned", "fitted", "fixed")


class Receiver:
    """``predict(force [B, L, 3], operator [B, L, 6]) -> [B, 3]`` in newtons."""

    kind: ClassVar[str] = "fixed"
    name: ClassVar[str] = ""
    window: int | None = None          # L of the fitted state; None: any window

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [p.name for p in sig.parameters.values()
                if p.name != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]

    def get_params(self) -> dict:
        """The constructor's keywords, as this receiver holds them."""
        return {k: getattr(self, k) for k in self._param_names()}

    def clone(self) -> Receiver:
        """A new, unfitted receiver with the same hyperparameters."""
        return type(self)(**self.get_params())

    def num_params(self) -> int:
        return 0

    def predict(self, force, operator) -> np.ndarray:
        raise NotImplementedError


class FixedReceiver(Receiver):
    """Nothing to learn: any window, no weights."""

    kind = "fixed"

    def __init__(self):
        self.manifest: dict = {}


class FittedReceiver(Receiver):
    """Fitted in closed form on the training windows. Subclasses implement
    :meth:`fit_arrays`, ``state()`` / ``load_state(tensors)`` (the weights file's tensors) and
    ``hyper()`` (what the manifest records of the fitted state)."""

    kind = "fitted"
    MAX_WINDOWS = 200_000

    def fit(self, split, *, budget: float | None = None, progress=None, seed: int = 0,
            max_windows: int = MAX_WINDOWS) -> FittedReceiver:
        """Fit on (a subsample, seeded by ``(seed, name)``, of) the windows of
        ``split.train``; ``budget`` and ``progress`` are accepted for the one ``fit``
        signature of every receiver that learns (a closed form takes seconds)."""
        ws = WindowSet(split.train, self.window, 1)
        rng = rng_for(seed, self.name)
        idx = np.sort(rng.choice(len(ws), min(max_windows, len(ws)), replace=False))
        xt, xo, y = ws.gather(idx)
        return self.fit_arrays(xt, xo[:, :ws.L], y[:, 0])

    def fit_arrays(self, force, operator, y) -> FittedReceiver:
        raise NotImplementedError

    @classmethod
    def count(cls, window: int) -> int:
        """Parameters once fitted with ``window``."""
        return 0
