"""Pretrain learned receivers on a broad family of simulated sessions: the starting point of
``xhap train --init pretrained`` (the default ``train.init = auto`` on under an hour of data).

    python scripts/pretrain.py [--models xhap,tcn] [--groups 24] [--budget-min 15]
                               [--out src/xhap/weights/pretrained]

The family (seed FAMILY_SEED, disjoint from the built-in worlds' 2025 and the benchmarks'):
``--groups`` "virtual users", each a small dataset of its own, as a user would bring:

* world: the virtual world (two in three groups) or the robot world; in the virtual world the
  device (Omni or Falcon), the rendering stiffness (the device's per-axis datasheet values, or
  U(0.4, 1) x its stable maximum), the contact damping U(0, 0.4) x its maximum, the grip gain
  U(1.5, 3), the server's position filter (none, or U(30, 120) Hz), the activity plans (brief
  or sustained contact: the contact duty cycle); every session also draws the simulator's own
  per-session ranges (tremor, arm impedance, hold forces, tap rates, ...; xhap.traces.params);
* then a random axis permutation with a random sign per axis applied to force, position and
  velocity together (the same scene turned or mirrored), and a force scale log-U(0.5, 2);
* 5 activities x 2 sessions x 60 s (the middle 80 %): session 0 trains, session 1 selects.

No free-space viscous field is in the family (benchmarks/bench_user_data.py has one), so that
benchmark measures a shift, not a member of the family.

Training mirrors fine-tuning: each batch comes from one group, and the module's normaliser
and ridge base are that group's own (fitted on its training sessions), exactly as
``xhap train`` sets them on a user's data; the core starts at a zero correction and learns
on free-running rollouts (``tuned`` recipe: H = 10, weights 0.7^(h-1)), the error measured in
units of the group's RMS one-step change (so no group dominates by its force scale). Selection
(kept weights): the mean over groups of the selection score (10-step free-running rollouts with
the loss's step weights, xhap.training.selection) relative to the group's ridge alone, every
``--eval-s`` seconds. Prints and records the cost.

Measured (2026-12-16, 2-core VM, defaults): 240 sessions simulated in 139 s, 15.1 min of
training, 1,629 batches; the relative selection score never went below the start's 1.0000
(1.0002-1.0020 at every check), so the result is the start itself and is not shipped
(docs/estimators.md, "Pretrained start").
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import hashlib
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

from xhap.activities import ACTIVITIES
from xhap.config import Config, rng_for
from xhap.estimators import Normalizer, get
from xhap.estimators.base import TorchEstimator, zero_correction
from xhap.estimators.classical import Ridge
from xhap.traces.dataset import base_params
from xhap.traces.params import sample_params
from xhap.traces.schema import Trace
from xhap.training import selection as SEL
from xhap.training.loss import horizon_weights
from xhap.training.start import PRETRAINED_DIR
from xhap.training.train import rollout
from xhap.windows import WindowSet

FAMILY_SEED = 9100
DURATION_S = 60.0


def group_recipe(g: int) -> dict:
    """The world, device, rendering and augmentation of group ``g`` (seeded)."""
    rng = rng_for(FAMILY_SEED, "group", g)
    world = "robot" if rng.random() < 1 / 3 else "virtual"
    r = {"world": world, "perm": rng.permutation(3).tolist(),
         "sign": rng.choice([-1.0, 1.0], 3).tolist(),
         "scale": float(math.exp(rng.uniform(math.log(0.5), math.log(2.0))))}
    if world == "virtual":
        r.update(device=str(rng.choice(["omni", "falcon"])),
                 stiffness="datasheet" if rng.random() < 0.5 else "stable",
                 stiffness_fraction=float(rng.uniform(0.4, 1.0)),
                 damping_fraction=float(rng.uniform(0.0, 0.4)),
                 grip_gain=float(rng.uniform(1.5, 3.0)),
                 position_filter_hz=0.0 if rng.random() < 0.4 else float(rng.uniform(30, 120)),
                 behaviour=str(rng.choice(["light", "sustained"])))
    return r


def _session(job) -> Trace:
    g, act, rep = job
    r = group_recipe(g)
    p = sample_params(rng_for(FAMILY_SEED, "params", g, act, rep), base_params(DURATION_S))
    seed = FAMILY_SEED + g
    if r["world"] == "robot":
        from xhap.traces.simulator import simulate

        tr = simulate(act, rep, seed, p)
    else:
        from xhap.traces.virtual import SCENE_PROFILES, simulate_virtual

        base = SCENE_PROFILES["stiff-contact" if r["behaviour"] == "sustained"
                              else "light-contact"]
        render = dataclasses.replace(base, **{k: r[k] for k in (
            "stiffness", "stiffness_fraction", "damping_fraction", "grip_gain",
            "position_filter_hz", "behaviour")})
        tr = simulate_virtual(act, rep, seed, p, r["device"], "custom", render=render)
    n = len(tr)
    tr = tr.slice(int(0.1 * n), int(0.9 * n))
    perm, sign = r["perm"], np.asarray(r["sign"])
    return Trace(tr.t, tr.pos[:, perm] * sign, tr.vel[:, perm] * sign,
                 tr.force[:, perm] * sign * r["scale"], {**tr.meta, "group": g}, tr.contact)


@dataclasses.dataclass
class Group:
    norm: Normalizer
    ridge: Ridge
    train: WindowSet
    val: WindowSet
    val_idx: np.ndarray
    ridge_val: float


def build_groups(n_groups: int, L: int, H: int, decay: float,
                 progress=print) -> list[Group]:
    weights = horizon_weights(H, decay).numpy()
    jobs = [(g, a, rep) for g in range(n_groups) for a in ACTIVITIES for rep in (0, 1)]
    t = time.perf_counter()
    with ProcessPoolExecutor(2) as pool:
        traces = list(pool.map(_session, jobs, chunksize=4))
    progress(f"simulated {len(traces)} sessions x {DURATION_S:g} s in "
             f"{time.perf_counter() - t:.0f} s")
    groups = []
    for g in range(n_groups):
        mine = [tr for (gg, _, _), tr in zip(jobs, traces) if gg == g]
        tr_train = [tr for tr in mine if tr.meta["repetition"] == 0]
        tr_val = [tr for tr in mine if tr.meta["repetition"] == 1]
        train, val = WindowSet(tr_train, L, H), WindowSet(tr_val, L, H)
        rng = rng_for(FAMILY_SEED, "windows", g)
        fit_idx = np.sort(rng.choice(len(train), min(50_000, len(train)), replace=False))
        xt, xo, y = train.gather(fit_idx)
        ridge = Ridge(L).fit_arrays(xt, xo[:, :L], y[:, 0])
        val_idx = np.sort(rng.choice(len(val), min(600, len(val)), replace=False))
        ridge_val = SEL.score(SEL.rollout_errors(ridge.predict, val, val_idx), weights)
        groups.append(Group(Normalizer.fit(tr_train), ridge, train, val, val_idx, ridge_val))
    return groups


def use(module, grp: Group) -> None:
    module.set_normalizer(grp.norm)
    module.anchor.set_ridge(grp.ridge)


def score(module, groups: list[Group], weights) -> float:
    """Mean over groups of the selection score (free-running 10-step rollouts, the loss's
    step weights; xhap.training.selection) relative to the group's ridge alone."""
    rel = []
    for grp in groups:
        use(module, grp)
        e = SEL.rollout_errors(SEL.module_predict(module), grp.val, grp.val_idx)
        rel.append(SEL.score(e, weights) / grp.ridge_val)
    return float(np.mean(rel))


def pretrain(name: str, groups: list[Group], cfg: Config, budget_s: float, eval_s: float,
             out: Path, family: dict) -> dict:
    tc, L = cfg.train, cfg.data.window
    torch.manual_seed(FAMILY_SEED)
    module, arch = get(name).module(L, "delta", "ridge")
    zero_correction(module)
    opt = torch.optim.Adam(module.parameters(), lr=tc.lr)
    w = horizon_weights(tc.horizon, tc.horizon_decay)
    rng = rng_for(FAMILY_SEED, "batches", name)
    gen = torch.Generator().manual_seed(FAMILY_SEED)
    t0 = time.perf_counter()
    use(module, groups[0])
    best, best_state, best_at = score(module, groups, w.numpy()), None, 0.0
    print(f"{name}: start (ridge alone) relative selection MSE {best:.4f}", flush=True)
    best_state = copy.deepcopy(module.state_dict())
    steps = windows = 0
    next_eval = eval_s
    while True:
        spent = time.perf_counter() - t0
        if spent >= budget_s:
            break
        frac = spent / budget_s
        for gp in opt.param_groups:      # halve the rate at half and at three quarters
            gp["lr"] = tc.lr * (0.5 if frac > 0.5 else 1.0) * (0.5 if frac > 0.75 else 1.0)
        module.train()
        grp = groups[int(rng.integers(len(groups)))]
        use(module, grp)
        idx = rng.choice(len(grp.train), tc.batch_size, replace=False)
        xt, xo, y = (torch.from_numpy(a) for a in grp.train.gather(idx))
        preds = rollout(module, xt, xo, y, max(0.0, 1.0 - frac), gen)
        d = (preds - y) / module.delta_std
        loss = ((d ** 2).mean(dim=(0, 2)) * w).sum()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(module.parameters(), tc.grad_clip)
        opt.step()
        steps += 1
        windows += tc.batch_size
        if spent >= next_eval or spent + 1.0 >= budget_s:
            next_eval += eval_s
            s = score(module, groups, w.numpy())
            print(f"{name}: {spent / 60:.1f} min, {steps} steps, relative selection MSE "
                  f"{s:.4f}" + (" (best)" if s < best else ""), flush=True)
            if s < best:
                best, best_at, best_state = s, spent, copy.deepcopy(module.state_dict())
    module.load_state_dict(best_state)
    use(module, groups[0])
    cost = {"seconds": time.perf_counter() - t0, "steps": steps, "windows": windows,
            "best_at_s": best_at, "machine": "2-core VM, CPU only"}
    man = {"seed": FAMILY_SEED, "dataset": family["fingerprint"], "dataset_name":
           "pretraining family", "family": family, "train": dataclasses.asdict(tc),
           "selection": {"relative_val_mse": best, "by": "mean over groups of the selection "
                                                         "score / the group's ridge alone"},
           "cost": cost, "note": "normaliser and ridge base are group 0's; fine-tuning "
                                 "replaces them with the user's own"}
    spec = get(name)
    path = spec.save(TorchEstimator(name, module, L), out / f"{name}.safetensors", man)
    print(f"{name}: {path} (relative selection MSE {best:.4f}, {cost['seconds'] / 60:.1f} min, "
          f"{steps} steps)", flush=True)
    return cost


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default="xhap")
    ap.add_argument("--groups", type=int, default=24)
    ap.add_argument("--budget-min", type=float, default=15.0, help="per model")
    ap.add_argument("--eval-s", type=float, default=60.0)
    ap.add_argument("--out", default=str(PRETRAINED_DIR))
    a = ap.parse_args()
    cfg = Config()
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    groups = build_groups(a.groups, cfg.data.window, cfg.train.horizon,
                          cfg.train.horizon_decay)
    recipes = [group_recipe(g) for g in range(a.groups)]
    fp = hashlib.sha256(repr((FAMILY_SEED, DURATION_S, recipes)).encode()).hexdigest()[:16]
    family = {"groups": a.groups, "sessions_per_group": 2 * len(ACTIVITIES),
              "duration_s": DURATION_S, "seed": FAMILY_SEED, "fingerprint": fp,
              "recipes": recipes}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in a.models.split(","):
        pretrain(name, groups, cfg, 60.0 * a.budget_min, a.eval_s, out, family)


if __name__ == "__main__":
    main()
