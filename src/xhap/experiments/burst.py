"""Effective PLR versus forced burst length (fig. burst_error).

Every loss event of the channel at the given SNR starts a burst: it and the next b - 1 packets
are lost (the channel's coherence time spanning b TTIs).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..link.simulate import lost_steps
from ..plotting import save_figure
from ..report import paper
from ..report.figures import FLOOR, color
from ..report.html import WHY_DATA, para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .runtime import Executor, Runtime

FEW_EVENTS = 30     # below this many loss events a row rests on too few bursts to be tight


def force_bursts(lost: np.ndarray, b: int, steps: int) -> np.ndarray:
    """Sorted unique steps lost when each loss in ``lost`` opens a burst of length ``b``."""
    if b <= 1 or lost.size == 0:
        return lost
    ext = (lost[:, None] + np.arange(b)[None, :]).ravel()
    return np.unique(ext[ext < steps])


def point(rt: Runtime, name: str, snr_db: float, mode: str) -> dict:
    cfg, E = rt.cfg, rt.cfg.experiments
    onsets = lost_steps(cfg.link, snr_db, E.sweep_steps, cfg.seed, "burst")   # streamed
    rows = {}
    for b in E.burst_lengths:
        lost = force_bursts(onsets, b, E.sweep_steps)
        if name == BASELINE:
            eff = [lost.size / E.sweep_steps] * len(E.burst_thresholds)
        else:
            k, r = rt.restorer(name).count(lost, list(E.burst_thresholds), mode)
            eff = [(k - x) / E.sweep_steps for x in r]
        rows[str(b)] = {"raw_plr": lost.size / E.sweep_steps, "effective_plr": eff}
    return {"events": int(onsets.size), "by_length": rows}


@dataclass(frozen=True)
class Point:
    model: str
    snr_db: float
    mode: str
    events: int                       # loss events (burst onsets) in the run
    by_length: dict = field(default_factory=dict)   # "b" -> {"raw_plr", "effective_plr"}


def run(rt: Runtime, executor: Executor | None = None, done=None) -> BurstResult:
    E = rt.cfg.experiments
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks = [(n, s, mode) for s in E.burst_snrs_db for mode in modes
             for n in [BASELINE, *rt.names] if not (n == BASELINE and mode != "paper")]
    vals = ex.map(point, rt.spec, tasks)
    pts = tuple(Point(n, float(s), mode, v["events"], v["by_length"])
                for (n, s, mode), v in zip(tasks, vals))
    return BurstResult(tuple(E.burst_lengths), tuple(E.burst_thresholds), E.sweep_steps,
                       rt.cfg.search.target_plr, pts)


def max_tolerated(by_length: dict, t_index: int, target: float) -> int:
    """Longest burst length whose effective PLR stays <= target (0 if none)."""
    best = 0
    for b, row in sorted(by_length.items(), key=lambda kv: int(kv[0])):
        if row["effective_plr"][t_index] <= target:
            best = int(b)
        else:
            break
    return best


@dataclass(frozen=True)
class BurstResult:
    key: ClassVar[str] = "burst"
    title: ClassVar[str] = "Consecutive burst errors (fig. burst_error)"
    lengths: tuple[int, ...] = ()
    thresholds: tuple[float, ...] = ()
    steps: int = 0
    target_plr: float = 1e-5
    points: tuple[Point, ...] = ()

    def to_json(self) -> dict:
        return {"lengths": list(self.lengths), "thresholds": list(self.thresholds),
                "steps": self.steps, "target_plr": self.target_plr,
                "points": [{"model": p.model, "snr_db": p.snr_db, "mode": p.mode,
                            "events": p.events, "by_length": p.by_length} for p in self.points]}

    def table(self) -> Table:
        return Table("burst", ("model", "snr_db", "mode", "burst_length", "threshold",
                               "effective_plr"),
                     tuple((p.model, p.snr_db, p.mode, int(k), T, v["effective_plr"][j])
                           for p in self.points for k, v in p.by_length.items()
                           for j, T in enumerate(self.thresholds)))

    def figures(self, out: Path) -> list[Path]:
        snrs = sorted({p.snr_db for p in self.points})

        def draw(axes):
            axes = np.atleast_2d(axes)
            for i, s in enumerate(snrs):
                for j, T in enumerate(self.thresholds):
                    ax = axes[i, j]
                    for p in self.points:
                        if p.snr_db != s or p.mode != "paper":
                            continue
                        L = [int(k) for k in p.by_length]
                        y = [max(p.by_length[str(k)]["effective_plr"][j], FLOOR) for k in L]
                        ax.semilogy(L, y, marker="o", ms=3, color=color(p.model),
                                    label=p.model)
                    ax.axhline(self.target_plr, color="k", lw=0.8, ls=":")
                    ax.set_title(f"SNR {s:g} dB, T_thr {T} N")
                    ax.set_xlabel("burst length (packets)")
                    ax.set_ylabel("effective PLR")
                    ax.grid(alpha=0.3)
            axes[0, 0].legend(fontsize=6)

        return [save_figure(out / "burst_error.png", draw, nrows=len(snrs),
                            ncols=len(self.thresholds), size=(11, 8))]

    def section(self, ctx: ReportContext) -> str:
        rows = []
        for p in self.points:
            for j, T in enumerate(self.thresholds):
                mx = max_tolerated(p.by_length, j, self.target_plr)
                pv = paper.BURST_MAX.get((int(p.snr_db), T)) if p.model == "xhap" else None
                rows.append([p.model, f"{p.snr_db:g}", f"{T:g}", p.mode, mx,
                             "-" if pv is None or p.mode != "paper" else pv])
        return section(self.title, table(["model", "SNR (dB)", "T_thr (N)", "mode",
                                          f"max burst meeting {self.target_plr:g}",
                                          "paper (xHAP)"], rows), para(self.summary()))

    def summary(self) -> str:
        s = (f"The longest forced burst that still meets effective PLR {self.target_plr:g}. "
             "Autoregressive restoration feeds each estimate back into the window, so errors "
             "compound with the burst length; the tolerated length depends on each "
             f"estimator's multi-step accuracy on our traces; {WHY_DATA}.")
        events = {p.snr_db: p.events for p in self.points if p.model == BASELINE}
        thin = [f"{snr:g} dB ({n} loss events)" for snr, n in sorted(events.items())
                if n < FEW_EVENTS]
        if thin:
            s += (f" In {self.steps:,} steps the channel opens few loss events at "
                  f"{', '.join(thin)}, so those rows rest on few bursts (raise "
                  f"experiments.sweep_steps for tighter figures).")
        return s


EXPERIMENT = Experiment("burst", "burst", "burst errors", run)
