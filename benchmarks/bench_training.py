"""Time to the shipped selection MSE: how long training takes to get as good as the shipped
weights did, on the built-in world they were trained on.

    python benchmarks/bench_training.py [--models xhap,tcn] [--budget-min 4] [--threads 0]
        [--batch 128] [--world virtual] [--recipe shipped|fast] [--lr-step N] [--lr-scale X]
        [--base zoh|ridge] [--seed N]

Each model trains from scratch with the recipe its shipped weights were trained with (the
``shipped`` recipe and scripts/train_shipped.py's per-model overrides, the seed of the config),
or with ``--recipe`` and the other changes given (``fast``: the rate halved every 5 epochs, the
weights' moving average scored and kept),
on the same dataset, for at most ``--budget-min`` minutes; the selection MSE is measured after
every epoch (as in training: the seeded selection windows), and the figure is the wall time of
the first epoch whose selection MSE is at or below the shipped manifest's best. The shipped
run's own time to that MSE is read from its manifest's history (they trained on one thread
of the same 2-core VM). ``--batch B`` trains with batch B and the learning rate scaled by
sqrt(B / 128) (the Adam rule of thumb). Prints a Markdown table (docs/benchmarks.md,
"Training speed").
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

from xhap.config import Config
from xhap.datasets import open_dataset
from xhap.estimators.spec import WEIGHTS_DIR

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from train_shipped import OVERRIDES  # noqa: E402


def shipped_target(world: str, name: str) -> tuple[float, float | None, int]:
    """(best selection MSE of the shipped run, the seconds it first reached it, its threads)."""
    man = json.loads((Path(WEIGHTS_DIR) / world / f"{name}.json").read_text())
    hist = man["history"]
    best = min(h["val_mse"] for h in hist)
    t = next(h["seconds"] for h in hist if h["val_mse"] <= best)
    return best, t, int(man["train"].get("threads", 0))


def main(argv=None) -> int:
    from xhap.training import train

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="xhap,tcn")
    ap.add_argument("--budget-min", type=float, default=4.0)
    ap.add_argument("--threads", type=int, default=0, help="0: every core")
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--world", default="virtual")
    ap.add_argument("--recipe", default="shipped",
                    help="train with this recipe (default: shipped, the weights' own; fast: "
                         "its rate halved every 5 epochs and the weights' moving average)")
    ap.add_argument("--seed", type=int, default=None,
                    help="the config's seed (default: the config's, 2025); it also draws the "
                         "built-in dataset")
    ap.add_argument("--base", default=None, help="train.base instead of the recipe's (zoh)")
    ap.add_argument("--lr-step", type=int, default=None,
                    help="halve the rate every N epochs (train.lr_step; the recipe's: 10)")
    ap.add_argument("--lr-scale", type=float, default=1.0,
                    help="learning rate x this (on top of the batch rule)")
    a = ap.parse_args(argv)
    rows = []
    for name in a.models.split(","):
        target, t_ship, th_ship = shipped_target(a.world, name)
        lr = OVERRIDES.get(name, {}).get("lr", Config().replace(
            **{"train.recipe": a.recipe}).train.lr)
        ch = {"data.world": a.world, "train.recipe": a.recipe, **{f"train.{k}": v for k, v in
              OVERRIDES.get(name, {}).items()}, "train.threads": a.threads,
              "train.budget_min": a.budget_min, "train.batch_size": a.batch,
              "train.lr": lr * math.sqrt(a.batch / 128) * a.lr_scale}
        if a.base:
            ch["train.base"] = a.base
        if a.seed is not None:
            ch["seed"] = a.seed
        if a.lr_step:
            ch["train.lr_step"] = a.lr_step
        cfg = Config().replace(**ch)
        ds = open_dataset(cfg)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            r = train(name, ds.split, cfg, tmp, progress=False)
            wall = time.perf_counter() - t0
        for h in r.history:
            print(f"  epoch {h['epoch'] + 1}: selection MSE {h['val_mse']:.3e} at "
                  f"{h['seconds']:.0f} s", flush=True)
        hit = next((h for h in r.history if h["val_mse"] <= target), None)
        best = min(h["val_mse"] for h in r.history)
        rows.append((name, target, t_ship, th_ship, hit["seconds"] if hit else None,
                     hit["epoch"] + 1 if hit else None, best, len(r.history), wall))
        print(f"{name}: target {target:.3e}, reached "
              + (f"at {hit['seconds']:.0f} s (epoch {hit['epoch'] + 1})" if hit else
                 f"never in {wall:.0f} s (best {best:.3e})"), flush=True)
    print(f"\n`--recipe {a.recipe} --threads {a.threads} --batch {a.batch} --budget-min "
          f"{a.budget_min:g}`\n")
    print("| model | shipped selection MSE | shipped: time to it | now: time to it | ratio | "
          "best in budget | epochs |")
    print("|---|---|---|---|---|---|---|")
    for name, target, ts, th, tn, ep, best, n, wall in rows:
        ratio = f"{tn / ts:.2f}" if tn and ts else "-"
        now = f"{tn:.0f} s (epoch {ep})" if tn else f"not within {wall:.0f} s"
        print(f"| {name} | {target:.3e} | {ts:.0f} s ({th} thread{'s' * (th != 1)}) | {now} | "
              f"{ratio} | {best:.3e} | {n} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
