"""The closed loop's goals, measured (docs/loop.md, "Where the goals stand").

1. The acknowledgment: deadband coding at 1 % i.i.d. loss (Gilbert-Elliott with loss only in
   its good state), with and without ``--ack``: force packets sent and the p99 / longest
   outage outside the JND of the perfect-link display, pooled over activities and seeds.
2. The moonshot: 1 % bursty loss (Gilbert-Elliott, mean burst 3 packets, every packet of the
   bad state lost) at 10 ms one-way delay: each receiver with and without TDPA, the share of
   contact time inside the JND and the contact losses beyond the lossless loop's.

    python scripts/loop_goals.py [--seeds 2] [--duration-s 20] [--models zoh,ridge,xhap]

Prints one line per configuration; every number is from runs of ``xhap.loop.run_loop``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from xhap.activities import ACTIVITIES
from xhap.config import Config
from xhap.estimators import window_of
from xhap.estimators.loading import load_for
from xhap.link.loss import loss_model
from xhap.loop import compare, run_loop


def _v(x) -> float:
    """A figure, NaN where the run had nothing to judge (None)."""
    return float("nan") if x is None else float(x)


def _runs(cfg, models, seeds, **kw):
    out = {}
    for name in models:
        est, _ = load_for(name, None, None, cfg.data.world)
        w = window_of(est, cfg.data.window)
        rows = []
        for s in range(seeds):
            c = cfg.replace(seed=cfg.seed + s)
            for a in ACTIVITIES:
                ref = run_loop(c, a, 0, None, 20, lossless=True, **kw)
                run = run_loop(c, a, 0, est, w, loss_model(c.link), None, **kw)
                rows.append((run, compare(run, ref, c.codec.k_jnd, c.codec.a_n)))
        out[name] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--models", default="zoh,ridge,xhap")
    args = ap.parse_args()
    base = Config().replace(**{"data.duration_s": args.duration_s,
                               "link.loss.model": "gilbert-elliott"})
    t0 = time.time()
    # 1. the acknowledgment, 1 % i.i.d. loss, 5 ms each way (round trip 10 ms)
    iid = base.replace(**{"link.loss.p_gb": 0.0, "link.loss.loss_good": 0.01})
    for ack in (False, True):
        rows = _runs(iid, ["zoh"], args.seeds, delay_ms=5.0, codec="deadband", ack=ack)["zoh"]
        sent = sum(m["packets"]["sent"] for _, m in rows)
        lost = sum(m["packets"]["lost_backward"] for _, m in rows)
        p99 = float(np.max([m["outage_ms_p99"] for _, m in rows]))
        longest = float(np.max([m["outage_ms_max"] for _, m in rows]))
        print(f"deadband ack={ack}: sent {sent} lost {lost} ({lost / max(sent, 1):.2%}), "
              f"worst session p99 outage {p99:.1f} ms, longest {longest:.1f} ms, JND inside "
              f"{np.nanmean([_v(m['jnd_inside']) for _, m in rows]):.4f}")
    # 2. the moonshot: 1 % bursty loss, mean burst 3, 10 ms each way
    pb = 1.0 / 3.0
    burst = base.replace(**{"link.loss.p_bg": pb, "link.loss.p_gb": 0.01 * pb / 0.99,
                            "link.loss.loss_good": 0.0, "link.loss.loss_bad": 1.0})
    models = args.models.split(",")
    for pas in ("none", "tdpa"):
        res = _runs(burst, models, args.seeds, delay_ms=10.0, passivity=pas)
        for name, rows in res.items():
            lost = np.mean([r.lost_backward.mean() for r, _ in rows])
            print(f"bursty 1 %, 10 ms, {name}, {pas}: lost {lost:.2%}, JND inside "
                  f"{np.nanmean([_v(m['jnd_inside']) for _, m in rows]):.4f} (worst session "
                  f"{np.nanmin([_v(m['jnd_inside']) for _, m in rows]):.4f}), contact losses "
                  f"{sum(m['contact_losses'] for _, m in rows)}, transparency RMS "
                  f"{np.mean([m['transparency']['rms_n'] for _, m in rows]):.4f} N, "
                  f"generated {np.mean([m['energy']['generated_j'] for _, m in rows]):.2e} J")
    print(f"({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
