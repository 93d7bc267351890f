"""The closed-loop experiment's time and sentences, with the open-loop results it builds on read
from a committed results file (docs/results/WORLD.json: its min_snr and model_table) instead of
recomputed.

    python benchmarks/bench_closed_loop.py [--world virtual] [--quick] [--workers 2]

Prints the wall time of ``xhap.experiments.closed_loop.run`` on the default config (or the
``--quick`` preset's loop keys) and the report's sentences.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from xhap.config import QUICK, Config
from xhap.experiments import Executor, Runtime, closed_loop
from xhap.experiments.min_snr import Curve, MinSnrResult
from xhap.experiments.model_table import ModelTableResult

ROOT = Path(__file__).resolve().parents[1]


def _min_snr(data: dict) -> MinSnrResult:
    curves = []
    for mcs, modes in data.items():
        for mode, models in modes.items():
            for name, rows in models.items():
                curves.append(Curve(mcs, mode, name, tuple(r["threshold"] for r in rows),
                                    tuple(r["min_snr_db"] for r in rows),
                                    tuple(r["spread_db"] for r in rows),
                                    tuple(tuple(r["per_seed_db"]) for r in rows)))
    return MinSnrResult(tuple(curves))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="virtual", choices=["virtual", "robot"])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    res = json.loads((ROOT / "docs" / "results" / f"{args.world}.json").read_text())
    cfg = Config().replace(**{"data.world": args.world})
    if args.quick:
        cfg = cfg.replace(**{k: v for k, v in QUICK.items() if k.startswith("loop.")})
    done = {"min_snr": _min_snr(res["min_snr"]),
            "model_table": ModelTableResult(table_rows=res["model_table"]["table"])}
    t = time.time()
    out = closed_loop.run(Runtime.create(cfg), Executor(args.workers), done)
    print(f"closed-loop ({'quick' if args.quick else 'default'}, {args.world}): "
          f"{time.time() - t:.1f} s, {len(out.rows)} runs, points {list(out.snrs_db)} dB")
    for s in out.summary():
        print(s)


if __name__ == "__main__":
    main()
