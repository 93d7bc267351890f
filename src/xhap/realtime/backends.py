"""One place that opens an estimator on a named inference backend.

    est = open_estimator("xhap", "native")      # or "torch", "onnx"
    est.predict(force [B, L, 3], operator [B, L, 6]) -> [B, 3]

``torch``: the PyTorch module (every model). ``onnx``: exported to a temporary ONNX file and
run by ONNX Runtime on one thread (learned models). ``native``: the C kernel
(:mod:`xhap.realtime.native`, xhap only). ``auto``: native for xhap where it builds, else
torch. The classical estimators (zoh, linear, ridge) are numpy and ignore the backend.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..errors import XhapError

BACKENDS = ("torch", "onnx", "native")


def supports(model: str, backend: str) -> bool:
    from ..estimators import LEARNED

    if backend == "torch":
        return True
    if model not in LEARNED:
        return False
    return backend == "onnx" or (backend == "native" and model == "xhap")


def resolve(model: str, backend: str) -> str:
    """``auto``: the native kernel for xhap where a C compiler is there, else torch."""
    if backend != "auto":
        return backend
    if model == "xhap":
        from .native import available

        if available():
            return "native"
    return "torch"


def open_estimator(model: str, backend: str = "torch", weights=None):
    from ..estimators import LEARNED, load

    backend = resolve(model, backend)
    if backend not in BACKENDS:
        raise XhapError(f"unknown backend {backend!r} (known: {', '.join(BACKENDS)})")
    est = load(model, weights)
    if backend == "torch" or model not in LEARNED:
        return est
    if not supports(model, backend):
        raise XhapError(f"backend {backend!r} does not implement {model!r}")
    if backend == "native":
        from .native import NativeXHap

        return NativeXHap.from_estimator(est)
    from .onnx_backend import OnnxEstimator, export_onnx

    with tempfile.TemporaryDirectory() as tmp:
        # the session holds the model in memory; the file can go
        return OnnxEstimator(export_onnx(model, Path(tmp) / f"{model}.onnx", weights))
