"""Estimators: xHAP, TCN, ConvLSTMTran and the classical receivers, behind one interface.

    from xhap.estimators import load, list_models
    est = load("xhap")                       # shipped weights
    y = est.predict(force_window, operator_window)   # [B, L, 3], [B, L, 6] -> [B, 3] (N)
"""

from .base import Estimator, Normalized, TorchEstimator
from .loading import load, load_learned, save_learned, save_ridge
from .registry import CLASSICAL, LEARNED, SPECS, WEIGHTS_DIR, build_module, list_models

__all__ = ["Estimator", "Normalized", "TorchEstimator", "load", "load_learned", "save_learned",
           "save_ridge", "list_models", "build_module", "SPECS", "LEARNED", "CLASSICAL",
           "WEIGHTS_DIR"]
