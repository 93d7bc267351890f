"""Small-data training: does ``train.augment = mirror`` pay on a user's few recordings?

    python benchmarks/bench_augment.py [--dir /tmp/xhap-augment] [--budget 2] [--models xhap]

Two generated sets unlike the built-in worlds, 5 activities x 3 repetitions x 120 s each,
written as Kinaesthetic CSV pairs (the user's path): ``falcon-viscous`` (the Novint Falcon
profile, stiff contact, a 4 N s/m viscous field over the workspace, seed 77: the set of
``bench_user_data.py``) and ``omni-light-viscous`` (the Omni with light contact and a 2 N s/m
field, seed 88). On each, every model of ``--models`` trains twice through ``xhap train``
within ``--budget`` minutes, with ``augment = none`` and ``mirror``, the other keys the
defaults; ridge is fitted once; ``xhap evaluate`` scores them on the reported repetition.
Prints one Markdown table per set.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from bench_user_data import xhap  # the benchmark beside this one (same folder)

from xhap.activities import ACTIVITIES
from xhap.config import rng_for
from xhap.traces.dataset import base_params
from xhap.traces.export import write_kinaesthetic
from xhap.traces.params import sample_params
from xhap.traces.virtual import SCENE_PROFILES, simulate_virtual

SETS = {"falcon-viscous": ("falcon", "stiff-contact", 4.0, 77),
        "omni-light-viscous": ("omni", "light-contact", 2.0, 88)}
REPS, DURATION_S = 3, 120.0


def _session(job):
    act, rep, (device, profile, viscous, seed) = job
    render = dataclasses.replace(SCENE_PROFILES[profile], viscous_nsm=viscous)
    p = sample_params(rng_for(seed, "params", act, rep), base_params(DURATION_S))
    return act, rep, simulate_virtual(act, rep, seed, p, device, profile, render=render)


def make(folder: Path, spec) -> None:
    jobs = [(a, r, spec) for a in ACTIVITIES for r in range(REPS)]
    with ProcessPoolExecutor(2) as pool:
        for act, rep, tr in pool.map(_session, jobs):
            write_kinaesthetic(tr, folder / act, f"trial{rep + 1}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", default="/tmp/xhap-augment")
    ap.add_argument("--budget", default="2")
    ap.add_argument("--models", default="xhap")
    ap.add_argument("--sets", default=",".join(SETS))
    a = ap.parse_args()
    for name in a.sets.split(","):
        root = Path(a.dir) / name
        data = root / "recordings"
        if not data.exists():
            make(data, SETS[name])
        rows = {}
        for aug in ("none", "mirror"):
            out = root / f"b{a.budget}-{aug}"
            conf = root / f"{aug}.toml"
            conf.write_text(f'[train]\naugment = "{aug}"\n')
            for m in a.models.split(","):
                if not (out / f"{m}.json").exists():
                    xhap("train", "--data", str(data), "--model", m, "--budget-min", a.budget,
                         "--out", str(out), "--config", str(conf))
            if not (out / "ridge.json").exists():
                xhap("train", "--data", str(data), "--model", "ridge", "--out", str(out))
            res = json.loads(xhap("evaluate", "--data", str(data), "--weights-dir", str(out),
                                  "--models", f"{a.models},ridge,zoh", "--json",
                                  "--latency-calls", "10"))
            for n, r in res["models"].items():
                if n in a.models.split(",") or aug == "none":
                    rows[f"{n} ({aug})" if n in a.models.split(",") else n] = r
        print(f"\n### {name}: {SETS[name]}, {a.budget} min per learned model\n")
        print("| receiver | MSE (N^2) | restored at 0.05 N | 10th lost sample at 0.05 N |")
        print("|---|---|---|---|")
        for n, r in rows.items():
            h = r["horizon"]
            print(f"| {n} | {r['mse']:.3e} | {100 * r['restoration_005']:.2f} % | "
                  f"{100 * h['restoration_005'][h['steps'].index(10)]:.1f} % |")


if __name__ == "__main__":
    main()
