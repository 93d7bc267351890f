"""How hard one-step estimation is in each world, device and scene profile: the share of
isolated losses a zero-order hold restores at 0.05 N (the paper's criterion), the share of
one-step changes above 0.05 N, contact share, exact-zero share, force rate and jerk in contact
(N/step, N/step^2; the paper's Sec. IV-C: ~0.025 / 0.05 N/step, jerk < 0.002 / 0.004) and peak
force, for 60 s sessions (seed 5). The figures in docs/data.md and docs/benchmarks.md ("How hard
each world is") come from this script.

    python benchmarks/bench_worlds.py [--seconds 60] [--seed 5]
"""

from __future__ import annotations

import argparse

from xhap.config import rng_for
from xhap.features import regime
from xhap.traces.dataset import base_params
from xhap.traces.params import sample_params
from xhap.traces.simulator import simulate
from xhap.traces.virtual import simulate_virtual


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=5)
    a = ap.parse_args()
    print(f"{'world':<30} {'activity':<13} {'zoh@0.05N':>10} {'|dF|>0.05N':>11} {'contact':>8} "
          f"{'zero':>6} {'rate_c':>7} {'jerk_c':>7} {'peak N':>7}")
    worlds = ("robot", "virtual/omni/stiff-contact", "virtual/omni/light-contact",
              "virtual/falcon/stiff-contact", "virtual/falcon/light-contact")
    for world in worlds:
        for act in ("rb_tap", "dyn_push", "rb_inter", "rb_push_hold"):
            if world == "robot":
                p = sample_params(rng_for(a.seed, "params", act, 0), base_params(a.seconds))
                tr = simulate(act, 0, a.seed, p)
            else:
                _, device, profile = world.split("/")
                tr = simulate_virtual(act, 0, a.seed, base_params(a.seconds), device=device,
                                      profile=profile)
            n = len(tr)                  # the activity phase (the trims of the dataset)
            r = regime([tr.slice(n // 10, n - n // 10)])
            print(f"{world:<30} {act:<13} {100 * r['zoh_restored_005']:>9.2f}% "
                  f"{100 * r['df_share_above_005']:>10.1f}% {100 * r['contact_share']:>7.0f}% "
                  f"{100 * r['zero_share']:>5.0f}% {r['rate_contact']:>7.4f} "
                  f"{r['jerk_contact']:>7.4f} {r['peak_force_n']:>7.2f}")


if __name__ == "__main__":
    main()
