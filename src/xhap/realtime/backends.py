"""One place that opens an estimator on a named inference backend.

    est = open_estimator("xhap", "native")      # or "torch", "onnx", "auto"
    est.predict(force [B, L, 3], operator [B, L, 6]) -> [B, 3]

Which backends a model has is its registry :class:`~xhap.estimators.spec.Spec`'s
``backends`` (preferred first). ``torch``: the PyTorch module. ``onnx``: exported to a
temporary ONNX file and run by ONNX Runtime on one thread. ``native``: the C kernel
(:mod:`xhap.realtime.native`). ``numpy``: the classical receivers. ``auto``: the first of the
model's backends that works on this machine (native needs a C compiler).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..errors import XhapError

BACKENDS = ("torch", "onnx", "native", "numpy")


def _available(backend: str) -> bool:
    if backend == "native":
        from .native import available

        return available()
    if backend == "onnx":
        try:
            import onnxruntime  # noqa: F401
        except ImportError:
            return False
    return True


def resolve(model: str, backend: str) -> str:
    """The backend that ``backend`` means for ``model`` (``auto``: first available)."""
    from ..estimators import get

    spec = get(model)
    if backend == "auto":
        return next((b for b in spec.backends if b != "onnx" and _available(b)),
                    spec.backends[-1])
    if backend not in BACKENDS:
        raise XhapError(f"unknown backend {backend!r} (known: auto, {', '.join(BACKENDS)})")
    if backend not in spec.backends:
        raise XhapError(f"model {model!r} runs on {', '.join(spec.backends)}, not {backend!r}")
    return backend


def _open_native(est, model: str, weights, world=None):
    from .native import NativeXHap

    return NativeXHap.from_estimator(est)


def _open_onnx(est, model: str, weights, world=None):
    from .onnx_backend import OnnxEstimator, export_onnx

    with tempfile.TemporaryDirectory() as tmp:
        # the session holds the model in memory; the file can go
        return OnnxEstimator(export_onnx(model, Path(tmp) / f"{model}.onnx", weights, world))


OPENERS = {"native": _open_native, "onnx": _open_onnx}


def on_backend(est, model: str, backend: str = "auto", weights=None, world: str | None = None):
    """``est`` (``model`` as loaded) run on ``backend`` (``auto``: the first of the model's
    backends that works here); its ``backend`` attribute says which."""
    b = resolve(model, backend)
    if b in OPENERS:
        ho = getattr(est, "handover", None)
        est = OPENERS[b](est, model, weights, world)
        if ho is not None:                 # the hand-over goes with it
            est.handover = ho
    est.backend = b
    return est


def open_estimator(model: str, backend: str = "auto", weights=None, world: str | None = None):
    """``model``'s estimator (weights from ``weights``, else the ones shipped for ``world``) on
    ``backend``; the returned object's ``backend`` attribute says which one runs it."""
    from ..estimators import load

    return on_backend(load(model, weights, world), model, backend, weights, world)
