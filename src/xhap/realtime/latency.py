"""Single-step latency of every model and backend at batch 1 on one thread."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np


def measure(est, L: int, calls: int = 10_000, warmup: int = 1000, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(1, L, 3)).astype(np.float32)
    o = rng.normal(size=(1, L, 6)).astype(np.float32) * 0.01
    for _ in range(warmup):
        est.predict(f, o)
    ts = np.empty(calls)
    for i in range(calls):
        t = time.perf_counter_ns()
        est.predict(f, o)
        ts[i] = time.perf_counter_ns() - t
    ts /= 1e3
    return {"p50_us": float(np.percentile(ts, 50)), "p99_us": float(np.percentile(ts, 99)),
            "p999_us": float(np.percentile(ts, 99.9)), "calls": calls}


def bench_all(models=("xhap", "tcn", "convlstmtran", "zoh", "linear", "ridge"),
              backends=("torch", "onnx"), calls: int = 10_000, progress=None) -> dict:
    import torch

    from ..estimators import LEARNED, load
    from .onnx_backend import OnnxEstimator, export_onnx

    torch.set_num_threads(1)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in models:
            est = load(name)
            L = getattr(est, "window", 20)
            if name not in LEARNED:
                out[f"{name}/numpy"] = measure(est, L, calls)
                continue
            for b in backends:
                if progress:
                    progress(f"{name}/{b}")
                if b == "torch":
                    out[f"{name}/torch"] = measure(est, L, calls)
                elif b == "onnx":
                    p = export_onnx(name, Path(tmp) / f"{name}.onnx")
                    out[f"{name}/onnx"] = measure(OnnxEstimator(p), L, calls)
    return out
