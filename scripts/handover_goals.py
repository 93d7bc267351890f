"""The hand-over's goals on a dataset's reported split: each receiver's share restored at
0.05 N at every loss 1..H of a burst with its ``auto`` hand-over, alone (``none``), and the
hold's.

    python scripts/handover_goals.py [--world virtual] [--data DIR --weights-dir W]
                                     [--models xhap,ridge,...] [--horizon 50] [--stride 100]

Bursts of H losses from every ``stride``-th window of the reported sessions (the burst horizon
metric's rollouts; one rollout per receiver, whose shown values with and without the hand-over
both follow from it). A cell is flagged ``<`` where the hand-over is below the hold or the
receiver alone by more than two standard errors of the paired difference over the bursts
(each burst +1, 0 or -1; bursts taken as independent, which neighbours of one session are not
quite: a rough spread, not the block spread of the Table II verdict).
"""

from __future__ import annotations

import argparse

import numpy as np

from xhap.config import Config, load
from xhap.datasets import open_dataset
from xhap.estimators import resolve
from xhap.estimators.loading import load_for
from xhap.estimators.spec import window_of
from xhap.evaluation import horizon_windows, rollout
from xhap.handover import NONE, THRESHOLD


def ok(shown, y) -> np.ndarray:
    """[N, H] restored at 0.05 N."""
    return np.abs(shown.astype(np.float64) - y).mean(axis=2) <= THRESHOLD


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world")
    ap.add_argument("--data")
    ap.add_argument("--weights-dir")
    ap.add_argument("--models")
    ap.add_argument("--config")
    ap.add_argument("--horizon", type=int, default=50)
    ap.add_argument("--stride", type=int, default=100)
    a = ap.parse_args()
    cfg = load(a.config) if a.config else Config()
    if a.world:
        cfg = cfg.replace(**{"data.world": a.world})
    if a.data:
        cfg = cfg.replace(**{"data.source": a.data})
    ds = open_dataset(cfg)
    H = a.horizon
    show = [k for k in (1, 2, 3, 5, 10, 20, 30, 50) if k <= H]
    print(f"{ds.name}, reported split: restored at {THRESHOLD} N at loss k of a burst "
          f"(auto / alone / the hold; '<': auto below either beyond 2 paired standard errors)")
    print("  receiver      n, m     " + "  ".join(f"k={k:<16}" for k in show))
    worst = {}
    for name in resolve(a.models.split(",") if a.models else None):
        est, _ = load_for(name, a.weights_dir, ds, cfg.data.world)
        ws = horizon_windows(ds.split.test, window_of(est, cfg.data.window), (H,), a.stride)
        xt, xo, y = ws.gather(np.arange(len(ws)))
        raw = rollout(est, xt, xo, H, handover=NONE)
        hold = np.broadcast_to(xt[:, -1:], raw.shape)
        k = np.arange(1, H + 1)[None]
        r_auto, r_none, r_hold = ok(est.handover.show(raw, hold, k), y), ok(raw, y), ok(hold, y)
        n = len(y)
        cells, below, under = [], [], {"alone": [], "hold": []}
        for j in range(H):
            for what, other in (("alone", r_none), ("hold", r_hold)):
                d = r_auto[:, j].astype(float) - other[:, j]
                if d.mean() + 2 * d.std(ddof=1) / np.sqrt(n) < 0:
                    under[what].append(j + 1)
            if any(j + 1 in v for v in under.values()):
                below.append(j + 1)
        for kk in show:
            j = kk - 1
            cells.append(f"{100 * r_auto[:, j].mean():5.1f}/{100 * r_none[:, j].mean():5.1f}/"
                         f"{100 * r_hold[:, j].mean():5.1f}{'<' if kk in below else ' '}")
        ho = est.handover
        print(f"  {name:<13} {str(ho.n):>4}, {ho.m:<3} " + "  ".join(cells))
        worst[name] = under
    print(f"{len(y)} bursts; the losses k where auto is below the hold, and below the receiver "
          f"alone, beyond the spread:")
    for name, u in worst.items():
        print(f"  {name:<13} below the hold: {u['hold'] or 'none'}; below alone: "
              f"{u['alone'] or 'none'}")


if __name__ == "__main__":
    main()
