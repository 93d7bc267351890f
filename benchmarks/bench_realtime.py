"""The native xhap kernel in a paced 1 kHz loop, against back-to-back calls.

    python benchmarks/bench_realtime.py [--ticks 3000] [--cpu N]

Back-to-back figures (what `xhap bench latency` reports) keep the weights in cache. A real loop
sleeps between ticks and the weights leave the caches meanwhile; this script measures
``finish`` and ``prepare`` called once per ms after a sleep, after a busy-wait, and back to
back, plus the kernel's own time measured inside C (no Python call overhead).
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import numpy as np

from xhap.estimators import load
from xhap.realtime.native import NativeXHap, has_avx512


def pct(a) -> str:
    p50, p99, p999 = np.percentile(np.asarray(a) / 1e3, [50, 99, 99.9])
    return f"p50 {p50:7.1f}  p99 {p99:7.1f}  p99.9 {p999:7.1f} us"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--cpu", type=int)
    args = ap.parse_args()
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    nat = NativeXHap.from_estimator(load("xhap"))
    print(f"AVX-512 path: {has_avx512()}")
    rng = np.random.default_rng(1)
    f = rng.normal(size=(1, 20, 3)).astype(np.float32)
    o = (rng.normal(size=(1, 20, 6)) * 0.05).astype(np.float32)
    ns = nat.kernel_times_ns(f, o, 20_000)[2000:]
    print(f"whole forward timed in C, back to back : {pct(ns)}")
    win, prefix, last = f[0], o[0, :-1], np.ascontiguousarray(o[0, -1])
    gc.disable()
    for mode in ("sleep", "busy", "back-to-back"):
        tp, tf = [], []
        nxt = time.perf_counter() + 1e-3
        for _ in range(args.ticks):
            if mode == "sleep":
                while time.perf_counter() < nxt:
                    time.sleep(5e-5)
            elif mode == "busy":
                while time.perf_counter() < nxt:
                    pass
            nxt += 1e-3
            t0 = time.perf_counter_ns()
            nat.prepare(win, prefix)
            t1 = time.perf_counter_ns()
            nat.finish(last)
            t2 = time.perf_counter_ns()
            tp.append(t1 - t0)
            tf.append(t2 - t1)
        skip = args.ticks // 10
        print(f"1 kHz, {mode:<12} prepare: {pct(tp[skip:])}")
        print(f"1 kHz, {mode:<12} finish : {pct(tf[skip:])}")
    gc.enable()


if __name__ == "__main__":
    main()
