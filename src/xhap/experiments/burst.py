"""Effective PLR versus forced burst length (fig. burst_error).

Every loss event of the channel at the given SNR starts a burst: it and the next b - 1 packets
are lost (the channel's coherence time spanning b TTIs).
"""

from __future__ import annotations

import numpy as np

from ..link.channel import draw_channel
from ..link.simulate import lost_indices
from .runtime import BASELINE, Executor, Runtime


def force_bursts(lost: np.ndarray, b: int, steps: int) -> np.ndarray:
    """Sorted unique steps lost when each loss in ``lost`` opens a burst of length ``b``."""
    if b <= 1 or lost.size == 0:
        return lost
    ext = (lost[:, None] + np.arange(b)[None, :]).ravel()
    return np.unique(ext[ext < steps])


def point(rt: Runtime, name: str, snr_db: float, mode: str) -> dict:
    cfg, E = rt.cfg, rt.cfg.experiments
    draws = draw_channel(cfg.link, E.sweep_steps, cfg.seed, stream="burst")
    onsets = lost_indices(draws, snr_db, cfg.link)
    rows = {}
    for b in E.burst_lengths:
        lost = force_bursts(onsets, b, E.sweep_steps)
        if name == BASELINE:
            eff = [lost.size / E.sweep_steps] * len(E.burst_thresholds)
        else:
            k, r = rt.restorer(name).count(lost, list(E.burst_thresholds), mode)
            eff = [(k - x) / E.sweep_steps for x in r]
        rows[str(b)] = {"raw_plr": lost.size / E.sweep_steps, "effective_plr": eff}
    return rows


def burst_error(rt: Runtime, executor: Executor | None = None) -> dict:
    E = rt.cfg.experiments
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks = [(n, s, mode) for s in E.burst_snrs_db for mode in modes
             for n in [BASELINE, *E.estimators] if not (n == BASELINE and mode != "paper")]
    vals = ex.map(point, rt.spec, tasks)
    out = {"lengths": list(E.burst_lengths), "thresholds": list(E.burst_thresholds),
           "steps": E.sweep_steps, "points": []}
    for (n, s, mode), v in zip(tasks, vals):
        out["points"].append({"model": n, "snr_db": s, "mode": mode, "by_length": v})
    return out


def max_tolerated(by_length: dict, t_index: int, target: float) -> int:
    """Longest burst length whose effective PLR stays <= target (0 if none)."""
    best = 0
    for b, row in sorted(by_length.items(), key=lambda kv: int(kv[0])):
        if row["effective_plr"][t_index] <= target:
            best = int(b)
        else:
            break
    return best
