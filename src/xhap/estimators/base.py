"""The one estimator interface, and the normalising wrapper that keeps everything in newtons.

Every estimator maps ``(force [B, L, 3], operator [B, L, 6]) -> force at t [B, 3]``, where
``force`` holds the L last forces (t-L .. t-1, N) and ``operator`` the operator states
(t-L+1 .. t; position m, velocity m/s). Learned estimators are ``torch.nn.Module``s with
``forward(force, operator)`` over *normalised* inputs; :class:`Normalized` wraps one with the
training split's statistics (stored as buffers, so they travel with the weights) and works in
physical units.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..config import OUTPUTS
from .normalize import Normalizer


class Normalized(nn.Module):
    """Physical-units front end of a learned estimator: standardise, predict, de-standardise.

    ``output`` is what the core's output means:

    * ``"absolute"`` (the paper, Eq. 26): the standardised force, ``y = c * std_f + mean_f``;
    * ``"delta"``: the change from the last received force in units of the RMS one-sample
      change, ``y = f[t-1] + c * delta_std`` (NLinear / RevIN's "subtract the last value"):
      an untrained core starts at the zero-order hold instead of at the mean force.

    The mode is recorded in the weights manifest (``"output"``); ``delta_std`` is a buffer of
    delta models only, so absolute weights keep the tensors they always had.
    """

    def __init__(self, core: nn.Module, norm: Normalizer | None = None,
                 output: str = "absolute"):
        super().__init__()
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")
        self.core, self.output = core, output
        n = norm or Normalizer(np.zeros(3), np.ones(3), np.zeros(6), np.ones(6), np.ones(3))
        self.register_buffer("force_mean", torch.tensor(n.force_mean, dtype=torch.float32))
        self.register_buffer("force_std", torch.tensor(n.force_std, dtype=torch.float32))
        self.register_buffer("op_mean", torch.tensor(n.op_mean, dtype=torch.float32))
        self.register_buffer("op_std", torch.tensor(n.op_std, dtype=torch.float32))
        if output == "delta":
            ds = n.delta_std if n.delta_std is not None else np.ones(3)
            self.register_buffer("delta_std", torch.tensor(ds, dtype=torch.float32))

    def set_normalizer(self, n: Normalizer) -> None:
        keys = ["force_mean", "force_std", "op_mean", "op_std"]
        if self.output == "delta":
            keys.append("delta_std")
        for k in keys:
            getattr(self, k).copy_(torch.tensor(getattr(n, k), dtype=torch.float32))

    def forward(self, force: torch.Tensor, operator: torch.Tensor) -> torch.Tensor:
        f = (force - self.force_mean) / self.force_std
        o = (operator - self.op_mean) / self.op_std
        c = self.core(f, o)
        if self.output == "delta":
            return force[:, -1] + c * self.delta_std
        return c * self.force_std + self.force_mean

    def num_params(self) -> int:
        return self.core.num_params()


class TorchEstimator:
    """Numpy front end of a :class:`Normalized` module (inference mode, batched); satisfies
    :class:`~xhap.estimators.spec.Estimator`."""

    def __init__(self, name: str, module: Normalized, window: int, batch: int = 8192,
                 manifest: dict | None = None):
        self.name, self.module, self.window, self.batch = name, module.eval(), window, batch
        self.manifest = manifest or {}

    @torch.inference_mode()
    def predict(self, force: np.ndarray, operator: np.ndarray) -> np.ndarray:
        out = np.empty((force.shape[0], 3), dtype=np.float32)
        for i in range(0, force.shape[0], self.batch):
            f = torch.from_numpy(np.ascontiguousarray(force[i:i + self.batch], np.float32))
            o = torch.from_numpy(np.ascontiguousarray(operator[i:i + self.batch], np.float32))
            out[i:i + self.batch] = self.module(f, o).numpy()
        return out

    def num_params(self) -> int:
        return self.module.num_params()
