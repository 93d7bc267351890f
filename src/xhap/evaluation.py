"""Evaluate estimators on the validation windows of the default dataset (paper Table II)."""

from __future__ import annotations

import resource
from dataclasses import dataclass

import numpy as np

from .config import Config
from .metrics import by_activity
from .windows import Split, WindowSet, prepare

VAL_STRIDE = 10  # every 10th validation window: 50,000 windows for the default dataset


@dataclass
class Windows:
    force: np.ndarray      # [N, L, 3]
    operator: np.ndarray   # [N, L, 6]
    target: np.ndarray     # [N, 3]
    activity: np.ndarray   # [N] str


def default_split(cfg: Config, progress=None) -> Split:
    from .traces.dataset import default_dataset

    return prepare(default_dataset(cfg, progress), cfg)


def windows_of(traces, L: int, stride: int = 1) -> Windows:
    ws = WindowSet(traces, L, 1, stride=stride)
    xt, xo, y = ws.gather(np.arange(len(ws)))
    return Windows(xt, xo, y[:, 0], ws.activity[ws.session])


def predict(est, w: Windows) -> np.ndarray:
    L = w.force.shape[1]
    window = getattr(est, "window", L)
    if window != L:
        raise ValueError(f"estimator {est.name} expects windows of {window}, got {L}")
    return est.predict(w.force, w.operator)


def evaluate(est, w: Windows, tau: float = 0.01) -> dict:
    pred = predict(est, w)
    out = by_activity(pred, w.target, w.activity, tau)
    out["params"] = est.num_params()
    return out


def latency(est, L: int, calls: int = 2000, warmup: int = 200, seed: int = 0) -> dict:
    """Single-step latency at batch 1 on one thread, microseconds (p50, p99, p99.9)."""
    import torch

    from .realtime.latency import measure

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        m = measure(est, L, calls, warmup, seed)
    finally:
        torch.set_num_threads(threads)
    return {"latency_p50_us": m["p50_us"], "latency_p99_us": m["p99_us"],
            "latency_p999_us": m["p999_us"]}


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def gpu_memory_mb(est, L: int) -> float | None:
    """Peak GPU memory of one batch-1 inference, when a GPU is present."""
    try:
        import torch
    except ImportError:
        return None
    if not torch.cuda.is_available() or not hasattr(est, "module"):
        return None
    m = est.module.to("cuda")
    torch.cuda.reset_peak_memory_stats()
    with torch.inference_mode():
        m(torch.zeros(1, L, 3, device="cuda"), torch.zeros(1, L, 6, device="cuda"))
    torch.cuda.synchronize()
    peak = torch.cuda.max_memory_allocated() / 2 ** 20
    est.module.to("cpu")
    return float(peak)
