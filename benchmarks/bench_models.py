"""Training windows per second and inference throughput/latency per learned model.

    python benchmarks/bench_models.py [--batches 10] [--batch-size 128] [--horizon 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from xhap.config import Config
from xhap.estimators import get, load, names
from xhap.evaluation import default_split
from xhap.realtime.cost import latency
from xhap.training import composite_loss
from xhap.training.train import rollout
from xhap.windows import WindowSet


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", type=int, default=10)
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--horizon", type=int, default=2)
    a = ap.parse_args()
    cfg = Config()
    split = default_split(cfg)
    L = cfg.data.window
    ws = WindowSet(split.train, L, a.horizon)
    rng = np.random.default_rng(0)
    print(f"torch threads: {torch.get_num_threads()}, batch {a.batch_size}, H = {a.horizon}")
    for name in names("learned"):
        m, _ = get(name).module(L)
        opt = torch.optim.Adam(m.parameters(), 1e-3)
        g = torch.Generator().manual_seed(0)
        times = []
        for b in range(a.batches + 2):
            xt, xo, y = (torch.from_numpy(x) for x in ws.gather(rng.integers(0, len(ws),
                                                                             a.batch_size)))
            t = time.perf_counter()
            loss = composite_loss(rollout(m, xt, xo, y, 0.5, g), y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if b >= 2:                       # the first two batches warm up
                times.append(time.perf_counter() - t)
        train_wps = a.batch_size / np.median(times)
        est = load(name)
        xt, xo, _ = ws.gather(np.arange(8192))
        t = time.perf_counter()
        est.predict(xt, xo[:, :L])
        infer_wps = 8192 / (time.perf_counter() - t)
        lat = latency(est, L, calls=1000)
        print(f"{name:<13} train {train_wps:8.0f} windows/s   inference {infer_wps:8.0f} "
              f"windows/s   batch-1 p50 {lat['latency_p50_us']:.0f} us, "
              f"p99 {lat['latency_p99_us']:.0f} us")


if __name__ == "__main__":
    main()
