"""A user's few recordings: does a learned receiver trained for 1, 2 or 5 minutes beat the
classical ones on data unlike the built-in worlds?

    python benchmarks/bench_user_data.py [--dir /tmp/xhap-user] [--budgets 1,2,5]
        [--models xhap,tcn,convlstmtran] [--ablation] [--config FILE]

The recordings: 5 activities x 3 repetitions x 120 s of the virtual world with another device
(the Novint Falcon profile: 3 kN/m on every axis, 8 N peak, not the Omni of the built-in world)
and a viscous field over the whole workspace (F = -4 N s/m x v, CHAI3D's cEffectViscosity, so
free space is not 0 N), seed 77, written as Kinaesthetic Client/Server CSV pairs, one folder per
activity: the user's path (docs/data.md). Each budget trains every learned model with the
defaults (``train.base = auto``) through the CLI; ridge and kalman are fitted once; ``xhap
evaluate`` scores every receiver on the reported (test) repetition; the learned receiver to use
is chosen on the selection repetition (:func:`xhap.evaluation.select_best`) and its reported
row printed. ``--ablation`` adds xhap at the largest budget with the other output
parametrisations: the absolute force (the paper's) and a correction on the hold (a correction
on ridge is the defaults' row when ``auto`` chose ridge on the selection split, as on these
recordings). Prints one Markdown table per budget (docs/benchmarks.md, "A user's few
recordings").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

from xhap.activities import ACTIVITIES
from xhap.config import Config, rng_for
from xhap.traces.dataset import base_params
from xhap.traces.export import write_kinaesthetic
from xhap.traces.params import sample_params
from xhap.traces.virtual import SCENE_PROFILES, simulate_virtual

SEED, DEVICE, VISCOUS_NSM, REPS, DURATION_S = 77, "falcon", 4.0, 3, 120.0


def xhap(*args: str) -> str:
    r = subprocess.run([sys.executable, "-m", "xhap", *args], capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"xhap {' '.join(args)} failed:\n{r.stderr[-2000:]}")
    return r.stdout


def _session(job):
    act, rep = job
    render = dataclasses.replace(SCENE_PROFILES["stiff-contact"], viscous_nsm=VISCOUS_NSM)
    p = sample_params(rng_for(SEED, "params", act, rep), base_params(DURATION_S))
    return act, rep, simulate_virtual(act, rep, SEED, p, DEVICE, "stiff-contact", render=render)


def make_recordings(folder: Path) -> None:
    from concurrent.futures import ProcessPoolExecutor

    jobs = [(a, r) for a in ACTIVITIES for r in range(REPS)]
    with ProcessPoolExecutor(2) as pool:
        for act, rep, tr in pool.map(_session, jobs):
            write_kinaesthetic(tr, folder / act, f"trial{rep + 1}")


def row(name: str, m: dict) -> str:
    h = m.get("horizon")
    h10 = f"{100 * h['restoration_005'][h['steps'].index(10)]:.1f} %" if h else "-"
    return (f"| {name} | {m['mse']:.3e} | {100 * m['restoration_005']:.2f} % | "
            f"{100 * m['rel_restoration_10']:.2f} % | {h10} |")


def evaluate(data: Path, weights: Path, models: str) -> dict:
    return json.loads(xhap("evaluate", "--data", str(data), "--weights-dir", str(weights),
                           "--models", models, "--json", "--latency-calls", "10"))


def choose(data: Path, weights: Path, names: list[str], config: str | None) -> str:
    """The learned receiver the *selection* repetition favours (never the reported one):
    :func:`xhap.evaluation.select_best` over ``names`` with the weights in ``weights``."""
    from xhap.config import load
    from xhap.datasets import open_dataset
    from xhap.evaluation import select_best

    cfg = (load(config) if config else Config()).replace(
        **{"data.source": str(data.resolve())})
    name, _ = select_best(open_dataset(cfg), str(weights), cfg.data.world, cfg.data.window,
                          names=names)
    return name


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", default="/tmp/xhap-user")
    ap.add_argument("--budgets", default="1,2,5")
    ap.add_argument("--models", default="xhap,tcn,convlstmtran")
    ap.add_argument("--ablation", action="store_true")
    ap.add_argument("--config", help="a config file every training also reads (e.g. [train] "
                                     "ema = 0.998); its name tags the output folders")
    a = ap.parse_args()
    root = Path(a.dir)
    data = root / "recordings"
    if not data.exists():
        make_recordings(data)
    print(xhap("data", "index", str(data)).strip().splitlines()[-1])
    fitted = root / "fitted"
    for m in ("ridge", "kalman"):
        if not (fitted / f"{m}.safetensors").exists():
            xhap("train", "--data", str(data), "--model", m, "--out", str(fitted))
    learned = [m for m in a.models.split(",") if m]
    budgets = [float(b) for b in a.budgets.split(",")]
    runs = [(b, {}) for b in budgets]
    if a.ablation:
        runs += [(max(budgets), {"output": out, "base": base})
                 for out, base in (("absolute", "none"), ("delta", "zoh"))]
    for budget, opts in runs:
        tag = "-".join(f"{k}-{v}" for k, v in opts.items()) or "default"
        if a.config:
            tag += f"-{Path(a.config).stem}"
        out = root / f"b{budget:g}-{tag}"
        names = learned if not opts else ["xhap"]
        for m in ("ridge", "kalman"):
            for suf in (".safetensors", ".json"):
                f = out / f"{m}{suf}"
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_bytes((fitted / f"{m}{suf}").read_bytes())
        secs = {}
        for m in names:
            done = out / f"{m}.json"
            if done.exists():                  # a rerun keeps the models already trained
                secs[m] = json.loads(done.read_text())["train_seconds"]
                continue
            flags = [x for k, v in opts.items() for x in (f"--{k}", v)]
            flags += ["--config", str(Path(a.config).resolve())] if a.config else []
            t = time.perf_counter()
            xhap("train", "--data", str(data), "--model", m, "--budget-min", f"{budget:g}",
                 "--out", str(out), *flags)
            secs[m] = time.perf_counter() - t
        res = evaluate(data, out, ",".join(names + ["zoh", "linear", "ridge", "kalman"]))
        print(f"\n### budget {budget:g} min, {tag} (test split {res['split']})\n")
        print("| receiver | MSE (N^2) | restored at 0.05 N | at 10 % relative | "
              "10th lost sample at 0.05 N |\n|---|---|---|---|---|")
        for n, m in res["models"].items():
            extra = ""
            if n in secs:
                man = json.loads((out / f"{n}.json").read_text())
                extra = (f" (base {man.get('base', '?')}, {secs[n] / 60:.1f} min, "
                         f"best epoch {man.get('epoch', '?')})")
            print(row(n + extra, m))
        chosen = choose(data, out, names, a.config)
        print(f"\nchosen on the selection split among {', '.join(names)} (restoration at "
              f"0.05 N, then MSE): {chosen}; its reported row: "
              f"{row(chosen, res['models'][chosen])}", flush=True)


if __name__ == "__main__":
    main()
