"""Restoration engine speed: 1e6 packet steps at PER ~ 1e-2 with the shipped xhap.

    python benchmarks/bench_restoration.py [--model xhap] [--steps 1000000]

Prints the time of the batched engine on a cold cache (first call), on a warm cache (the
one-step predictions kept, as in an SNR search), and the plain per-sample loop on a slice
for comparison.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from xhap.config import Config
from xhap.estimators import load
from xhap.evaluation import default_split
from xhap.link.channel import draw_channel
from xhap.link.simulate import lost_indices
from xhap.restoration import Stream, StreamRestorer, restore_loop


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="xhap")
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--snr-db", type=float, default=18.8, help="18.8 dB gives PER ~ 1e-2")
    a = ap.parse_args()
    torch.set_num_threads(os.cpu_count() or 1)
    cfg = Config()
    split = default_split(cfg)
    stream = Stream.from_traces(split.val)
    est = load(a.model)
    draws = draw_channel(cfg.link, a.steps, cfg.seed, "bench")
    lost = lost_indices(draws, a.snr_db, cfg.link)
    per = lost.size / a.steps
    print(f"{a.steps:,} steps at {a.snr_db} dB: {lost.size:,} losses (PER {per:.2e})"
          f", {torch.get_num_threads()} torch threads")
    r = StreamRestorer(est, stream, cfg.data.window)
    for label in ("cold cache", "warm cache"):
        t = time.perf_counter()
        k, res = r.count(lost, [0.1], "paper")
        print(f"batched engine, {label}: {time.perf_counter() - t:.2f} s "
              f"(restored {int(res[0]):,} of {k:,})")
    n = 20_000
    f, o = stream.segments[0]
    mask = np.zeros(n, bool)
    mask[lost[lost < n]] = True
    t = time.perf_counter()
    restore_loop(f[:n], o[:n], mask, est, cfg.data.window, 0.1)
    dt = time.perf_counter() - t
    print(f"plain loop on the first {n:,} steps ({mask.sum()} losses): {dt:.2f} s "
          f"-> ~{dt * lost.size / max(mask.sum(), 1):.0f} s for the whole run")


if __name__ == "__main__":
    main()
