"""Single-step latency of every model and backend at batch 1 on one thread.

Each figure is the wall time of one Python-level call (``time.perf_counter_ns`` around it), after
a warm-up, with the garbage collector off during the timed loop (what a real-time loop does; a
collection is a pause of its own, not the estimator's). ``xhap/native-split`` times the
deadline-critical ``finish`` of the split forward, each call right after a ``prepare`` of the
same window, as the 1 kHz loop runs them; the ``prepare`` figures ride along in the same entry.
"""

from __future__ import annotations

import gc
import time
from contextlib import contextmanager

import numpy as np


def _stats(ns: np.ndarray, prefix: str = "") -> dict:
    us = ns / 1e3
    return {f"{prefix}p50_us": float(np.percentile(us, 50)),
            f"{prefix}p99_us": float(np.percentile(us, 99)),
            f"{prefix}p999_us": float(np.percentile(us, 99.9))}


@contextmanager
def _no_gc():
    was = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _inputs(L: int, seed: int):
    rng = np.random.default_rng(seed)
    f = rng.normal(size=(1, L, 3)).astype(np.float32)
    o = rng.normal(size=(1, L, 6)).astype(np.float32) * 0.01
    return f, o


# at least this many timed calls however slow the backend (p99.9 needs 1000), then as many as
# fit in ``budget_s`` seconds, at most ``calls``
MIN_CALLS = 2000


def measure(est, L: int, calls: int = 10_000, warmup: int = 1000, seed: int = 0,
            budget_s: float | None = None) -> dict:
    """Batch-1 ``predict`` latency over ``calls`` timed calls after ``warmup`` untimed ones;
    with ``budget_s`` the timed loop ends once that much time has passed and MIN_CALLS (or
    ``calls``, if fewer) are in ("calls" reports how many were timed)."""
    f, o = _inputs(L, seed)
    for _ in range(warmup):
        est.predict(f, o)
    ts = np.empty(calls)
    floor = min(calls, MIN_CALLS)
    end = None if budget_s is None else time.perf_counter_ns() + int(budget_s * 1e9)
    n = calls
    with _no_gc():
        for i in range(calls):
            t = time.perf_counter_ns()
            est.predict(f, o)
            ts[i] = time.perf_counter_ns() - t
            if end is not None and i + 1 >= floor and t > end:
                n = i + 1
                break
    return {**_stats(ts[:n]), "calls": n}


def measure_split(est, L: int, calls: int = 10_000, warmup: int = 1000, seed: int = 0,
                  budget_s: float | None = None) -> dict:
    """``finish`` latency (the critical path) with a ``prepare`` before each call
    (``budget_s`` as in :func:`measure`)."""
    f, o = _inputs(L, seed)
    f, prefix, last = f[0], o[0, :-1], np.ascontiguousarray(o[0, -1])
    for _ in range(warmup):
        est.prepare(f, prefix)
        est.finish(last)
    tp = np.empty(calls)
    tf = np.empty(calls)
    floor = min(calls, MIN_CALLS)
    end = None if budget_s is None else time.perf_counter_ns() + int(budget_s * 1e9)
    n = calls
    with _no_gc():
        for i in range(calls):
            t0 = time.perf_counter_ns()
            est.prepare(f, prefix)
            t1 = time.perf_counter_ns()
            est.finish(last)
            tf[i] = time.perf_counter_ns() - t1
            tp[i] = t1 - t0
            if end is not None and i + 1 >= floor and t0 > end:
                n = i + 1
                break
    return {**_stats(tf[:n]), "calls": n, **_stats(tp[:n], "prepare_")}


def bench_all(models=None, backends=("torch", "onnx", "native"), calls: int = 10_000,
              progress=None, skipped=None, budget_s: float | None = None,
              warmup: int = 1000) -> dict:
    """``{"MODEL/BACKEND": {"p50_us", "p99_us", "p999_us", "calls"}}`` for every model
    (default: all registered) on each of ``backends`` it has; models that run only on numpy
    (the classical receivers) are ``MODEL/numpy``. Backends that fail to open are left out
    (``skipped`` collects why)."""
    import torch

    from ..errors import XhapError
    from ..estimators import get, resolve
    from .backends import open_estimator

    torch.set_num_threads(1)
    out = {}
    models = resolve(models)
    python = [b for b in backends if b != "c"]     # "c" is timed in C, below
    for name in models:
        have = get(name).backends
        chosen = ([b for b in python if b in have] if have != ("numpy",) else ["numpy"]) \
            if python else []
        for b in chosen:
            if progress:
                progress(f"{name}/{b}")
            try:
                est = open_estimator(name, b)
            except XhapError as exc:
                if skipped is not None:
                    skipped[f"{name}/{b}"] = str(exc)
                continue
            L = est.window or 20
            out[f"{name}/{b}"] = measure(est, L, calls, warmup, budget_s=budget_s)
            if hasattr(est, "prepare"):
                out[f"{name}/{b}-split"] = measure_split(est, L, calls, warmup,
                                                         budget_s=budget_s)
    if "c" in backends:
        from .latency_c import bench_c

        out.update(bench_c(models, calls, progress, skipped))
    return out
