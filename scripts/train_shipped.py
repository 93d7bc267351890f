"""Train the shipped weights (xhap, tcn, convlstmtran, ridge, kalman) on a built-in world.

    python scripts/train_shipped.py [--world virtual] [--models xhap,tcn,...] [--ablation]
                                    [--budget-min 10] [--threads 1] [--runs runs]

The learned models train with the ``shipped`` recipe (one-step targets on the hold, from
scratch; the default ``tuned`` adds rollouts and a ridge base), each
within ``--budget-min`` on the 2-core reference machine; where that departs from the paper
the manifest's ``departures`` says so. Selection (early stopping, the best epoch) uses the
selection split, never the reported one. ``--ablation`` first trains xhap briefly at several
history lengths L (docs/estimators.md); ``scripts/ablate_recipe.py`` is the recipe ablation.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from xhap.config import Config
from xhap.datasets import open_dataset
from xhap.datasets.provenance import provenance
from xhap.estimators import get
from xhap.evaluation import VAL_STRIDE, evaluate, windows_of
from xhap.io import write_json
from xhap.training import fit, train

# per-model departures from the shipped recipe (config.RECIPES["shipped"])
OVERRIDES = {
    "xhap": {},
    "tcn": {},
    # the Transformer diverges at 3e-3 (and wobbles at 1e-3): 3e-4
    "convlstmtran": {"lr": 3e-4},
}


def departures(recipe: dict, n_train: int, history: list | None = None,
               budget_min: float = 0.0) -> list[str]:
    """How the recipe departs from the paper's, with the epochs that actually ran."""
    ran = len(history) if history is not None else recipe["epochs"]
    why = ("early stopping" if ran < recipe["epochs"] and not budget_min
           else f"a {budget_min:g}-minute budget" if ran < recipe["epochs"] else "")
    return [f"{ran} of {recipe['epochs']} planned epochs ran" + (f" ({why})" if why else "")
            + " (the paper does not state E)",
            f"{recipe['windows_per_epoch']:,} of {n_train:,} training windows drawn per epoch "
            "(the paper uses all)",
            f"rollout horizon H = {recipe['horizon']} for scheduled teacher forcing",
            f"recipe {recipe['recipe']!r}: loss weights {recipe['lambda_mse']:g} / "
            f"{recipe['lambda_rel']:g}, output {recipe['output']!r} (paper: 0.5 / 0.5, "
            "absolute)",
            "trained on the simulated built-in dataset, not the Phantom Omni recordings"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default="xhap,tcn,convlstmtran,ridge,kalman")
    ap.add_argument("--ablation", action="store_true")
    ap.add_argument("--runs", default="runs")
    ap.add_argument("--out", help="default: src/xhap/weights/WORLD")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    ap.add_argument("--world", choices=["virtual", "robot"], default="virtual")
    ap.add_argument("--budget-min", type=float, default=0.0,
                    help="cap each learned model's training (minutes; 0: the recipe's epochs)")
    a = ap.parse_args()
    cfg = Config().replace(**{"train.recipe": "shipped", "train.threads": a.threads,
                              "data.world": a.world,
                              "train.budget_min": a.budget_min})
    ds = open_dataset(cfg, progress=print)
    split = ds.split
    prov = provenance(ds)
    L = cfg.data.window
    val = windows_of(split.val, L, stride=VAL_STRIDE)
    n_train = sum(len(t) - L for t in split.train)

    if a.ablation:
        res = {}
        for window in (10, 20, 40):
            c = cfg.replace(**{"data.window": window, "train.epochs": 3,
                               "train.windows_per_epoch": 20_000, "train.horizon": 1,
                               "train.val_windows": 10_000})
            r = train("xhap", split, c, Path(a.runs) / f"ablation-L{window}", progress=False)
            res[window] = r.best_val_mse
            print(f"ablation L={window}: best val MSE {r.best_val_mse:.4e} N^2 "
                  f"({r.seconds:.0f} s)", flush=True)
        write_json(Path(a.runs) / "ablation.json", res)

    out = Path(a.out or f"src/xhap/weights/{a.world}")
    for name in a.models.split(","):
        t0 = time.perf_counter()
        spec = get(name)
        if spec.kind == "fitted":
            est = fit(name, split, cfg)
            m = evaluate(est, val)
            spec.save(est, out / f"{name}.safetensors", {
                **prov, "seed": cfg.seed, "metrics": m, "val_stride": VAL_STRIDE,
                "fit_windows": 200_000, "selection": "val"})
            print(f"{name}: mse {m['mse']:.3e} r@0.05 {m['restoration_005']:.3f}", flush=True)
            continue
        c = cfg.replace(**{f"train.{k}": v for k, v in OVERRIDES[name].items()})
        recipe = dataclasses.asdict(c.train)
        r = train(name, split, c, Path(a.runs) / a.world / name, progress=False,
                  provenance=prov)
        est = spec.load(Path(a.runs) / a.world / name / "best.safetensors")
        man = est.manifest
        m = evaluate(est, val)
        spec.save(est, out / f"{name}.safetensors", {
            **prov, "seed": cfg.seed, "epoch": man["epoch"], "metrics": m,
            "val_stride": VAL_STRIDE, "train": dataclasses.asdict(c.train),
            "recipe": c.train.recipe, "selection": "val",
            "history": r.history, "train_seconds": r.seconds, "departures":
            departures(recipe, n_train, r.history, a.budget_min)})
        kept = "the start (epoch -1)" if r.best_epoch < 0 else f"epoch {r.best_epoch + 1}"
        print(f"{name}: kept {kept}, mse {m['mse']:.3e}, "
              f"r@0.05 {m['restoration_005']:.3f}, r@0.1 {m['restoration_01']:.3f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
