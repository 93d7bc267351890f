"""Estimators: xHAP, TCN, ConvLSTMTran and the classical receivers, behind one interface.

    from xhap.estimators import load, get, names
    est = load("xhap")                       # shipped weights
    y = est.predict(force_window, operator_window)   # [B, L, 3], [B, L, 6] -> [B, 3] (N)
    get("tcn").build(window=20)              # a fresh, untrained one

Every estimator satisfies :class:`Estimator`; :mod:`.registry` knows each by name (a
:class:`Spec`: build, load, save, parameter count, backends).
"""

from .base import Normalized, TorchEstimator
from .check import ReceiverCheckError, check_receiver
from .normalize import Normalizer
from .receiver import FittedReceiver, FixedReceiver, Receiver
from .registry import REGISTRY, get, list_models, load, names, register, resolve, unregister
from .spec import (
                   DEFAULT_WORLD,
                   WEIGHTS_DIR,
                   Estimator,
                   FittedSpec,
                   FixedSpec,
                   LearnedSpec,
                   Spec,
                   require_window,
                   shipped_path,
                   window_of,
)

__all__ = ["Receiver", "FixedReceiver", "FittedReceiver", "check_receiver",
           "ReceiverCheckError", "Estimator", "Normalized", "Normalizer", "TorchEstimator",
           "Spec", "FixedSpec",
           "FittedSpec", "LearnedSpec", "REGISTRY", "register", "unregister", "get", "names",
           "resolve", "load", "list_models", "window_of", "require_window", "WEIGHTS_DIR",
           "DEFAULT_WORLD", "shipped_path"]
