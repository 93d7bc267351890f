"""Choose the shipped receivers' hand-over in a burst on a built-in world's selection split.

    python scripts/choose_handover.py [--world virtual] [--models xhap,ridge,...]

For each receiver (its shipped weights, run alone: ``restoration.handover = none``) the
candidates of :func:`xhap.handover.choose` are scored on bursts of 50 losses from
every 100th window of the selection sessions (never the reported ones); the choice goes into the
weights' manifest (``handover``), or for a receiver without weights into the world's
``handover.json``. ``xhap train`` does the same for the weights it writes.
"""

from __future__ import annotations

import argparse
import json
import time

from xhap.config import Config
from xhap.datasets import open_dataset
from xhap.estimators import get, names
from xhap.estimators.spec import shipped_path
from xhap.io import write_json
from xhap.training.workflow import handover_record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="virtual", choices=("virtual", "robot"))
    ap.add_argument("--models", default="", help="comma list (default: every receiver)")
    args = ap.parse_args()
    cfg = Config().replace(**{"data.world": args.world})
    ds = open_dataset(cfg)
    folder = shipped_path("zoh", args.world).parent
    fixed_path = folder / "handover.json"
    fixed = json.loads(fixed_path.read_text()) if fixed_path.exists() else {}
    table = fixed.get("receivers", {})
    for n in [m for m in args.models.split(",") if m] or names():
        t0 = time.perf_counter()
        spec = get(n)
        if spec.has_weights and not shipped_path(n, args.world).exists():
            print(f"{n}: no shipped weights for {args.world}: skipped")
            continue
        rec = handover_record(spec.load(None, args.world), ds, cfg)
        if spec.has_weights:
            mpath = shipped_path(n, args.world).with_suffix(".json")
            man = json.loads(mpath.read_text())
            man["handover"] = rec
            write_json(mpath, man)
        else:
            table[n] = rec
        k10 = rec["horizon"] >= 10
        print(f"{n}: n={rec['n']} m={rec['m']} ({time.perf_counter() - t0:.1f} s)"
              + (f"; restored at the 10th loss {rec['restored'][9]:.3f} (alone "
                 f"{rec['receiver'][9]:.3f}, hold {rec['hold'][9]:.3f})" if k10 else ""))
    if table:
        write_json(fixed_path, {"dataset": ds.fingerprint, "dataset_name": ds.name,
                                "split": "val", "receivers": table})


if __name__ == "__main__":
    main()
