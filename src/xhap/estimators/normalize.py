"""Per-channel standardisation of the estimator inputs (training-split statistics)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..traces.schema import Trace


@dataclass
class Normalizer:
    """Per-channel standardisation; statistics come from the training split only."""

    force_mean: np.ndarray
    force_std: np.ndarray
    op_mean: np.ndarray
    op_std: np.ndarray
    # RMS of the one-sample force change: the output scale of a model that predicts the
    # change from the last force (``train.output = "delta"``)
    delta_std: np.ndarray | None = None

    @classmethod
    def fit(cls, traces: list[Trace]) -> Normalizer:
        f = np.concatenate([t.force for t in traces])
        o = np.concatenate([t.operator for t in traces])
        d = np.concatenate([np.diff(t.force, axis=0) for t in traces])
        return cls(f.mean(0), np.maximum(f.std(0), 1e-6), o.mean(0), np.maximum(o.std(0), 1e-9),
                   np.maximum(np.sqrt((d ** 2).mean(0)), 1e-6))

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("force_mean", "force_std", "op_mean",
                                                        "op_std")}

    @classmethod
    def from_dict(cls, d: dict) -> Normalizer:
        return cls(*(np.asarray(d[k], dtype=np.float64) for k in ("force_mean", "force_std",
                                                                  "op_mean", "op_std")))
