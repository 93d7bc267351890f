"""Default-dataset generation time (5 activities x 3 repetitions x 120 s) and window gathering.

    python benchmarks/bench_data.py
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from xhap.config import Config
from xhap.traces.dataset import generate
from xhap.windows import WindowSet, prepare


def main() -> None:
    cfg = Config()
    d = cfg.data
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        paths = generate(tmp, d.activities, d.repetitions, cfg.seed, d.duration_s)
        dt = time.perf_counter() - t
        print(f"generate: {len(paths)} sessions x {d.duration_s:g} s on {os.cpu_count()} cores "
              f"in {dt:.1f} s ({dt / len(paths):.2f} s per session per core share)")
        from xhap.traces.formats import load_npz

        traces = [load_npz(p) for p in paths]
    sp = prepare(traces, cfg.data.trim_head, cfg.data.trim_tail, cfg.data.val_repetitions)
    t = time.perf_counter()
    ws = WindowSet(sp.train, L=d.window, H=8)
    build = time.perf_counter() - t
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    for _ in range(100):
        ws.gather(rng.integers(0, len(ws), 256))
    g = (time.perf_counter() - t) / 100
    print(f"windows: {len(ws):,} training windows built in {build * 1e3:.0f} ms; "
          f"gather of 256 (L={d.window}, H=8) in {g * 1e3:.2f} ms "
          f"({256 / g / 1e3:.0f}k windows/s)")


if __name__ == "__main__":
    main()
