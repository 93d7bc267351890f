"""Network capacity: admitted users versus bandwidth (fig. network_capacity).

The paper leaves the resource model open. Default (``capacity_model = "resource-elements"``):
every 1 ms each user sends one N_b-bit packet, which takes ceil(N_b / eta) resource elements
(REs) per diversity copy (eta = b(M) R); the band holds B x 1 ms REs, so with N users each gets
``c(N) = min(L_div, floor(B * 1 ms / (N ceil(N_b / eta))))`` copies. N users are admitted when
c(N) >= 1 and every one of them (independent shadowing and fading at the given mean SNR, c(N)
diversity branches) meets the effective PLR target. The capacity is the largest such N.
Resource models are looked up in ``RESOURCE_MODELS``; add one there to swap it.
"""

from __future__ import annotations

import math

import numpy as np

from ..link.channel import draw_channel
from ..link.simulate import lost_indices
from .runtime import BASELINE, Executor, Runtime


def re_copies(n_users: int, bandwidth_hz: float, link) -> int:
    per_copy = math.ceil(link.packet_bits / link.spectral_efficiency)
    res = bandwidth_hz * 1e-3
    return min(link.l_div, int(res // (n_users * per_copy)))


RESOURCE_MODELS = {"resource-elements": re_copies}


def point(rt: Runtime, name: str, snr_db: float, copies: int, users: tuple) -> list[float]:
    """Effective PLR of each user in ``users`` (seeded by user index) with ``copies`` branches."""
    cfg, E = rt.cfg, rt.cfg.experiments
    out = []
    for u in users:
        draws = draw_channel(cfg.link, E.capacity_steps, cfg.seed, stream=f"user{u}",
                             l_div=copies)
        lost = lost_indices(draws, snr_db, cfg.link)
        if name == BASELINE or lost.size == 0:
            out.append(lost.size / E.capacity_steps)
            continue
        if lost.size > E.max_raw_plr * E.capacity_steps:
            out.append(lost.size / E.capacity_steps)
            continue
        k, r = rt.restorer(name).count(lost, [E.capacity_threshold], "paper")
        out.append((k - int(r[0])) / E.capacity_steps)
    return out


def network_capacity(rt: Runtime, executor: Executor | None = None, chunk: int = 16) -> dict:
    cfg, E = rt.cfg, rt.cfg.experiments
    ex = executor or Executor(1)
    copies_of = RESOURCE_MODELS[E.capacity_model]
    link = cfg.link
    per_copy = math.ceil(link.packet_bits / link.spectral_efficiency)
    bws = [b * 1e6 for b in E.capacity_bandwidths_mhz]
    runs = [(BASELINE, E.capacity_snr_baseline_db)] + [(n, E.capacity_snr_restored_db)
                                                       for n in E.estimators]
    tasks, keys = [], []
    for name, snr in runs:
        for c in range(1, link.l_div + 1):
            n_max = int(max(bws) * 1e-3 // (per_copy * c))
            for a in range(0, n_max, chunk):
                tasks.append((name, snr, c, tuple(range(a, min(n_max, a + chunk)))))
                keys.append((name, c))
    vals = ex.map(point, rt.spec, tasks)
    pools: dict = {}
    for k, v in zip(keys, vals):
        pools.setdefault(k, []).extend(v)
    target = cfg.search.target_plr
    models = {}
    for name, snr in runs:
        admitted = []
        for B in bws:
            best = 0
            for n in range(1, int(B * 1e-3 // per_copy) + 1):
                c = copies_of(n, B, link)
                if c < 1:
                    break
                plrs = np.asarray(pools.get((name, c), []))[:n]
                if plrs.size == n and (plrs <= target).all():
                    best = n
            admitted.append(best)
        models[name] = {"snr_db": snr, "admitted": admitted}
    return {"bandwidths_mhz": list(E.capacity_bandwidths_mhz), "threshold": E.capacity_threshold,
            "resource_model": E.capacity_model, "res_per_copy": per_copy,
            "steps_per_user": E.capacity_steps, "target_plr": target, "models": models}
