"""The cost columns of Table II: single-step latency (batch 1, one thread) and memory."""

from __future__ import annotations

import resource

from ..estimators.spec import window_of


def latency(est, default_window: int, calls: int = 2000, warmup: int = 200,
            seed: int = 0) -> dict:
    """Single-step latency at batch 1 on one thread, microseconds (p50, p99, p99.9)."""
    import torch

    from .latency import measure

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        m = measure(est, window_of(est, default_window), calls, warmup, seed)
    finally:
        torch.set_num_threads(threads)
    return {"latency_p50_us": m["p50_us"], "latency_p99_us": m["p99_us"],
            "latency_p999_us": m["p999_us"]}


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def gpu_memory_mb(est, default_window: int) -> float | None:
    """Peak GPU memory of one batch-1 inference, when a GPU is present (else None)."""
    import torch

    if not torch.cuda.is_available() or not hasattr(est, "module"):
        return None
    L = window_of(est, default_window)
    m = est.module.to("cuda")
    torch.cuda.reset_peak_memory_stats()
    with torch.inference_mode():
        m(torch.zeros(1, L, 3, device="cuda"), torch.zeros(1, L, 6, device="cuda"))
    torch.cuda.synchronize()
    peak = torch.cuda.max_memory_allocated() / 2 ** 20
    est.module.to("cpu")
    return float(peak)
