"""Minimum SNR versus restoration threshold for effective PLR 1e-5 (fig. snr_vs_threshold)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..config import parse_mcs
from ..link.search import min_snr_single
from .runtime import BASELINE, Executor, Runtime, link_for


def point(rt: Runtime, name: str, mcs_item: str, mode: str, seed_index: int,
          thresholds: tuple) -> list[float]:
    """Min SNR of one estimator (or the baseline) for one seed, at every threshold."""
    cfg, E = rt.cfg, rt.cfg.experiments
    link = link_for(cfg, *parse_mcs(mcs_item))
    search = dataclasses.replace(cfg.search, steps=E.steps, seeds=1, tol_db=E.tol_db)
    if name == BASELINE:
        v = min_snr_single(link, search, cfg.seed, seed_index)
        return [v] * len(thresholds)
    r = rt.restorer(name)
    return [min_snr_single(link, search, cfg.seed, seed_index,
                           r.loss_counter(T, mode, E.steps, E.max_raw_plr)) for T in thresholds]


def min_snr_vs_threshold(rt: Runtime, executor: Executor | None = None) -> dict:
    """{"qpsk:0.602": {"baseline": [{threshold, min_snr_db, spread_db}], "xhap": [...], ...,
    "deployable": {"xhap": [...], ...}}, ...}"""
    E = rt.cfg.experiments
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    names = [BASELINE] + list(E.estimators)
    tasks, keys = [], []
    for m in E.min_snr_mcs:
        for mode in modes:
            ths = tuple(E.thresholds) if mode == "paper" else tuple(E.deployable_thresholds)
            for n in names:
                if n == BASELINE and mode != "paper":
                    continue
                for s in range(E.seeds):
                    tasks.append((n, m, mode, s, ths))
                    keys.append((m, mode, n, ths))
    vals = ex.map(point, rt.spec, tasks)
    out: dict = {}
    groups: dict = {}
    for k, v in zip(keys, vals):
        groups.setdefault(k, []).append(v)
    for (m, mode, n, ths), per_seed in groups.items():
        arr = np.asarray(per_seed)                     # [seeds, thresholds]
        rows = [{"threshold": float(T), "min_snr_db": float(arr[:, j].mean()),
                 "spread_db": float(arr[:, j].std(ddof=1)) if arr.shape[0] > 1 else 0.0,
                 "per_seed_db": arr[:, j].tolist()} for j, T in enumerate(ths)]
        slot = out.setdefault(m, {})
        if mode == "paper":
            slot[n] = rows
        else:
            slot.setdefault("deployable", {})[n] = rows
    return out
