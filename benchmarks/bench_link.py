"""Link-model throughput: packet-steps per second of a 1e6-step PLR run, and one min-SNR search.

    python benchmarks/bench_link.py [--steps 1000000] [--repeats 5]

Run it with one thread (OMP_NUM_THREADS=1) for the one-core figure.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from xhap.config import Config
from xhap.link import min_snr, simulate_plr
from xhap.link.ber import per_from_snr_db
from xhap.link.channel import draw_channel


def naive_numpy(link, mu, steps, seed):
    """The plain reference: every packet through erfc and pow, no cut-off, float64 draws."""
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(steps)
    s = np.empty(steps)
    s[0] = link.sigma_sh_db * w[0]
    from scipy.signal import lfilter

    s[1:] = lfilter([np.sqrt(1 - link.rho ** 2) * link.sigma_sh_db], [1, -link.rho], w[1:],
                    zi=[link.rho * s[0]])[0]
    g = rng.standard_exponential((link.l_div, steps)).mean(axis=0)
    snr = mu + s + 10 * np.log10(g)
    p = per_from_snr_db(snr, link)
    return int((rng.random(steps) < p).sum())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    cfg = Config()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    simulate_plr(cfg.link, 25.0, 10_000, 0)  # warm-up (cut-off cache, imports)
    for name, fn in [("xhap simulate_plr", lambda i: simulate_plr(cfg.link, 25.0, a.steps, i)),
                     ("naive numpy", lambda i: naive_numpy(cfg.link, 25.0, a.steps, i)),
                     ("draw_channel only", lambda i: draw_channel(cfg.link, a.steps, i))]:
        times = []
        for i in range(a.repeats):
            t = time.perf_counter()
            fn(i)
            times.append(time.perf_counter() - t)
        best = min(times)
        print(f"{name:<20} {a.steps / best / 1e6:7.1f} M packet-steps/s  "
              f"(best of {a.repeats}: {best * 1e3:.1f} ms, median {np.median(times) * 1e3:.1f} ms)")
    t = time.perf_counter()
    res = min_snr(cfg.link, cfg.search, cfg.seed)
    dt = time.perf_counter() - t
    print(f"min-SNR search: {cfg.search.seeds} seeds x {cfg.search.steps:.0e} steps in "
          f"{dt:.2f} s ({dt / cfg.search.seeds:.3f} s per seed) -> "
          f"{res.min_snr_db:.2f} +- {res.spread_db:.2f} dB")


if __name__ == "__main__":
    main()
