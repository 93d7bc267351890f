"""The own-data goal: ``xhap train --data PATH --model xhap --budget-min 5`` on a folder of
rendered-scene recordings gives an estimator that beats the zero-order hold on that data's test
split.

    python benchmarks/bench_own_data.py [--dir /tmp/xhap-own] [--device falcon] [--budget-min 5]

The recordings are virtual-world sessions (another seed, by default the Novint Falcon profile,
not the Omni of the shipped weights) written as Kinaesthetic Client/Server CSV pairs, one
folder per activity, three repetitions each, 90 s: the user's path (docs/data.md), not the
built-in dataset. Prints the test-split metrics of xhap, zoh, ridge and kalman.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from xhap.activities import ACTIVITIES
from xhap.traces.dataset import _one
from xhap.traces.export import write_kinaesthetic


def xhap(*args: str) -> str:
    r = subprocess.run([sys.executable, "-m", "xhap", *args], capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"xhap {' '.join(args)} failed:\n{r.stderr[-2000:]}")
    return r.stdout


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", default="/tmp/xhap-own")
    ap.add_argument("--device", default="falcon", choices=["omni", "falcon"])
    ap.add_argument("--budget-min", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=77)
    a = ap.parse_args()
    root = Path(a.dir)
    data = root / "recordings"
    if not data.exists():
        for act in ACTIVITIES:
            for rep in (1, 2, 3):
                tr = _one((act, rep, a.seed, 90.0, "virtual", a.device))
                write_kinaesthetic(tr, data / act, f"trial{rep}")
    print(xhap("data", "index", str(data)).strip().splitlines()[-1])
    t = time.perf_counter()
    xhap("train", "--data", str(data), "--model", "xhap", "--budget-min", str(a.budget_min),
         "--out", str(root / "weights"))
    train_s = time.perf_counter() - t
    for m in ("ridge", "kalman"):
        xhap("train", "--data", str(data), "--model", m, "--out", str(root / "weights"))
    res = json.loads(xhap("evaluate", "--data", str(data), "--weights-dir",
                          str(root / "weights"), "--models", "xhap,zoh,ridge,kalman",
                          "--json", "--latency-calls", "10"))
    print(f"xhap trained {train_s / 60:.1f} min; test split ({res['split']}):")
    for n, m in res["models"].items():
        h = m.get("horizon")
        h10 = (f", 10th lost {100 * h['restoration_005'][h['steps'].index(10)]:.1f} %"
               if h else "")
        print(f"  {n:7s} mse {m['mse']:.3e} N^2, restored at 0.05 N "
              f"{100 * m['restoration_005']:.2f} %{h10}")
    print("best:", res["best"]["overall"])


if __name__ == "__main__":
    main()
