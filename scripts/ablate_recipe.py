"""Recipe ablation: each row changes the training recipe, trains for a fixed wall-time budget,
and scores on the *selection* split (never the reported one).

    python scripts/ablate_recipe.py [--model xhap] [--world virtual] [--budget-min 3]
                                    [--threads 1] [--rows A,B,...] [--runs runs/ablation]

Rows are cumulative from the paper's recipe (``train.recipe = "paper"``); each prints MSE
(N^2), restoration at 0.05 N (one step) and after 10 steps of a burst (autoregressive,
Algorithm 2), and the minutes it trained. Results go to RUNS/ablation.json (a row at a time,
so an interrupted run keeps what it measured); docs/estimators.md records the table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from xhap.config import Config
from xhap.datasets import open_dataset
from xhap.estimators import get
from xhap.evaluation import VAL_STRIDE, evaluate, horizon, windows_of
from xhap.io import write_json
from xhap.training import train

PAPER = {"train.recipe": "paper"}
MSE = {**PAPER, "train.lambda_mse": 1.0, "train.lambda_rel": 0.0}
LR = {**MSE, "train.lr": 1e-3, "train.batch_size": 256, "train.lr_step": 4}
DELTA = {**LR, "train.output": "delta", "train.base": "zoh"}
ROWS = {
    "A": ("paper recipe (composite loss 0.5/0.5, lr 3e-3, batch 128, H 2, absolute)", PAPER),
    "B": ("A + MSE loss only (lambda_rel 0)", MSE),
    "C": ("B + lr 1e-3, batch 256, lr step 4 epochs", LR),
    "D": ("C + delta output (change from the last force)", DELTA),
    "E": ("D with H 1 (no rollout)", {**DELTA, "train.horizon": 1}),
    "F": ("D with H 4", {**DELTA, "train.horizon": 4}),
    "G": ("D with H 8", {**DELTA, "train.horizon": 8}),
    "H": ("E with lr 3e-3, batch 128, lr step 10 (B's optimiser)",
          {**MSE, "train.output": "delta", "train.base": "zoh", "train.horizon": 1}),
    "T": ("the shipped weights' recipe (its own epochs and windows; the tuned default before "
          "2026-12-16)", {"train.recipe": "shipped"}),
    "U": ("the tuned default: T as a correction on the better classical receiver, 10-step "
          "rollouts weighted 0.7^(h-1)",
          {"train.recipe": "tuned"}),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="xhap")
    ap.add_argument("--world", default="virtual", choices=["virtual", "robot"])
    ap.add_argument("--budget-min", type=float, default=3.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rows", default=",".join(ROWS))
    ap.add_argument("--runs", default="runs/ablation")
    a = ap.parse_args()
    runs = Path(a.runs) / a.world / a.model
    cfg = Config().replace(**{"data.world": a.world})
    ds = open_dataset(cfg, progress=print)
    L = cfg.data.window
    sel = windows_of(ds.split.val, L, stride=VAL_STRIDE)
    out_file = runs / "ablation.json"
    res = json.loads(out_file.read_text()) if out_file.exists() else {}
    base = {"zoh": evaluate(get("zoh").build(L), sel)}
    hz = horizon(get("zoh").build(L), ds.split.val, L, stride=500)
    base["zoh"]["h10_005"] = hz["restoration_005"][hz["steps"].index(10)]
    res["zoh"] = {"what": "zero-order hold (reference)", **base["zoh"], "minutes": 0.0}
    for row in a.rows.split(","):
        what, changes = ROWS[row]
        c = cfg.replace(**{**changes, "train.threads": a.threads, "train.epochs": 100,
                           "train.windows_per_epoch": 20_000, "train.val_windows": 10_000,
                           "train.budget_min": a.budget_min, "train.patience": 100})
        if row == "T":      # the default as shipped: its own epochs and windows, same budget
            c = cfg.replace(**{**changes, "train.threads": a.threads,
                               "train.budget_min": a.budget_min})
        t0 = time.perf_counter()
        r = train(a.model, ds.split, c, runs / row, progress=False)
        est = get(a.model).load(runs / row / "best.safetensors")
        m = evaluate(est, sel)
        hz = horizon(est, ds.split.val, L, stride=500)
        res[row] = {"what": what, "changes": changes, "mse": m["mse"],
                    "restoration_005": m["restoration_005"],
                    "restoration_01": m["restoration_01"],
                    "h10_005": hz["restoration_005"][hz["steps"].index(10)],
                    "epochs": len(r.history), "best_epoch": r.best_epoch,
                    "minutes": (time.perf_counter() - t0) / 60.0}
        write_json(out_file, res)
        print(f"{row}: {what}: mse {m['mse']:.3e} r@0.05 {m['restoration_005']:.4f} "
              f"h10 r@0.05 {res[row]['h10_005']:.4f} ({res[row]['minutes']:.1f} min)",
              flush=True)
    print("\n| row | recipe change | select MSE (N^2) | restoration @0.05 N | after 10 lost "
          "@0.05 N | minutes |\n|---|---|---|---|---|---|")
    for k, v in res.items():
        print(f"| {k} | {v['what']} | {v['mse']:.3e} | {100 * v['restoration_005']:.2f} % | "
              f"{100 * v['h10_005']:.2f} % | {v['minutes']:.1f} |")


if __name__ == "__main__":
    main()
