"""Effective PLR versus restoration threshold for several MCSs at fixed SNRs (fig. MCS_all)."""

from __future__ import annotations

from ..config import parse_mcs
from ..link.channel import draw_channel
from ..link.simulate import lost_indices
from .runtime import BASELINE, Executor, Runtime, link_for


def point(rt: Runtime, name: str, mcs_item: str, snr_db: float, mode: str) -> dict:
    cfg, E = rt.cfg, rt.cfg.experiments
    link = link_for(cfg, *parse_mcs(mcs_item))
    draws = draw_channel(link, E.sweep_steps, cfg.seed, stream="mcs")
    lost = lost_indices(draws, snr_db, link)
    raw = lost.size / E.sweep_steps
    if name == BASELINE:
        return {"raw_plr": raw, "effective_plr": [raw] * len(E.mcs_thresholds)}
    k, restored = rt.restorer(name).count(lost, list(E.mcs_thresholds), mode)
    return {"raw_plr": raw, "effective_plr": [(k - r) / E.sweep_steps for r in restored]}


def plr_vs_threshold(rt: Runtime, executor: Executor | None = None) -> dict:
    E = rt.cfg.experiments
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks = [(n, m, s, mode) for s in E.mcs_snrs_db for m in E.mcs_list for mode in modes
             for n in [BASELINE, *E.estimators] if not (n == BASELINE and mode != "paper")]
    vals = ex.map(point, rt.spec, tasks)
    out: dict = {"thresholds": list(E.mcs_thresholds), "steps": E.sweep_steps, "points": []}
    for (n, m, s, mode), v in zip(tasks, vals):
        out["points"].append({"model": n, "mcs": m, "snr_db": s, "mode": mode, **v})
    return out
