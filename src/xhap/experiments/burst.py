"""Effective PLR versus forced burst length (fig. burst_error).

Every loss event of the channel at the given SNR starts a burst: it and the next b - 1 packets
are lost (the channel's coherence time spanning b TTIs). Per receiver, SNR and threshold the
result gives the longest burst length that holds the target effective PLR; the report ranks
the receivers by it, or says that it is saturated where every restoring receiver holds the
target at every length tried (or none holds it even for isolated losses).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..link.loss import loss_model
from ..plotting import save_figure
from ..report import compare, paper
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
    R = rt.cfg.restoration
    onsets = loss_model(cfg.link).lost_steps(E.sweep_steps, cfg.seed, "burst", snr_db)
    rows = {}
    for b in E.burst_lengths:
        lost = force_bursts(onsets, b, E.sweep_steps)
        if name == BASELINE:
            eff = [lost.size / E.sweep_steps] * len(R.burst)
        else:
            k, r = rt.restorer(name).count(lost, list(R.burst), mode)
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
    R = rt.cfg.restoration
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks = [(n, s, mode) for s in E.burst_snrs_db for mode in modes
             for n in [BASELINE, *rt.names] if not (n == BASELINE and mode != "paper")]
    vals = ex.map(point, rt.spec, tasks)
    pts = tuple(Point(n, float(s), mode, v["events"], v["by_length"])
                for (n, s, mode), v in zip(tasks, vals))
    return BurstResult(tuple(E.burst_lengths), tuple(R.burst), E.sweep_steps,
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

    def max_burst(self, p: Point) -> list[int]:
        """Per threshold: the longest burst length of point ``p`` that holds the target."""
        return [max_tolerated(p.by_length, j, self.target_plr)
                for j in range(len(self.thresholds))]

    def held(self, mode: str = "paper") -> list[dict]:
        """Per (SNR, threshold) of ``mode``: every model's longest burst holding the target,
        and whether the metric is saturated there (``all``: every restoring receiver holds it
        at every length tried; ``none``: none holds it even at the shortest; else null)."""
        top = max(self.lengths) if self.lengths else 0
        out = []
        for s in sorted({p.snr_db for p in self.points if p.mode == mode}):
            pts = [p for p in self.points if p.snr_db == s and p.mode == mode]
            for j, T in enumerate(self.thresholds):
                mx = {p.model: self.max_burst(p)[j] for p in pts}
                rest = [v for n, v in mx.items() if n != BASELINE]
                sat = None
                if rest and all(v >= top for v in rest):
                    sat = "all"
                elif rest and all(v == 0 for v in rest):
                    sat = "none"
                out.append({"snr_db": s, "threshold": T, "mode": mode, "max_burst": mx,
                            "saturated": sat})
        return out

    def to_json(self) -> dict:
        return {"lengths": list(self.lengths), "thresholds": list(self.thresholds),
                "steps": self.steps, "target_plr": self.target_plr,
                "points": [{"model": p.model, "snr_db": p.snr_db, "mode": p.mode,
                            "events": p.events, "by_length": p.by_length,
                            "max_burst": self.max_burst(p)} for p in self.points],
                "held": self.held("paper")}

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
                mx = f">= {mx}" if self.lengths and mx >= max(self.lengths) else mx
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
        s += self.ranking()
        events = {p.snr_db: p.events for p in self.points if p.model == BASELINE}
        thin = [f"{snr:g} dB ({n} loss events)" for snr, n in sorted(events.items())
                if n < FEW_EVENTS]
        if thin:
            s += (f" In {self.steps:,} steps the channel opens few loss events at "
                  f"{', '.join(thin)}, so those rows rest on few bursts (raise "
                  f"experiments.sweep_steps for tighter figures).")
        return s

    def bracket(self, held: int) -> tuple[int, int | None]:
        """The true longest burst held, from the lengths tried: ``held`` (the longest tried
        that holds) up to one below the next length tried (None: beyond the longest)."""
        longer = [b for b in sorted(self.lengths) if b > held]
        return held, (longer[0] - 1 if longer else None)

    def ranking(self) -> str:
        """One sentence per (SNR, threshold), paper mode: the receivers ranked by the longest
        burst they hold, the paper's xHAP beside ours, or that the metric is saturated."""
        if not self.lengths:
            return ""
        top = max(self.lengths)
        tried = ", ".join(str(b) for b in sorted(self.lengths))
        s = f" Lengths tried: {tried}; paper mode:"
        for h in self.held("paper"):
            mx, snr, T = h["max_burst"], h["snr_db"], h["threshold"]
            where = f" At {snr:g} dB, T_thr {T:g} N"
            restoring = [n for n in mx if n != BASELINE]
            if h["saturated"] == "all":
                base = mx.get(BASELINE)
                also = ("" if base is None else "; so does the baseline" if base >= top else
                        f"; the baseline {base}")
                s += (f"{where} every restoring receiver holds effective PLR "
                      f"{self.target_plr:g} at every length tried (up to {top}{also}): the "
                      f"metric is saturated and does not rank {compare.names_phrase(restoring)}.")
            elif h["saturated"] == "none":
                s += (f"{where} no restoring receiver holds {self.target_plr:g} even for "
                      f"isolated losses: the metric does not rank them.")
            elif len(restoring) > 1 and len({mx[n] for n in restoring}) == 1:
                v = mx[restoring[0]]
                s += (f"{where} every restoring receiver holds the target up to the same "
                      f"length, {v} (the baseline {mx.get(BASELINE, '-')}): a tie, the lengths "
                      f"tried do not rank them.")
            else:
                order = sorted(mx, key=lambda n: -mx[n])
                best = compare.leaders({n: mx[n] for n in restoring}, lower_is_better=False)
                s += (f"{where} the longest burst held: " + ", ".join(
                    f"{n} {'>= ' if mx[n] >= top else ''}{mx[n]}" for n in order)
                    + (f"; most: <b>{compare.names_phrase(best)}</b>"
                       + (" (a tie)" if len(best) > 1 else "") if best else "") + ".")
            pv = paper.BURST_MAX.get((int(snr), T))
            if pv is not None and "xhap" in mx and float(snr).is_integer():
                lo, hi = self.bracket(mx["xhap"])
                ours = (f">= {lo}" if hi is None else str(lo) if hi == lo else f"{lo}-{hi}")
                if lo <= pv and (hi is None or pv <= hi):
                    d = "the same" if hi == lo else "consistent: the lengths tried bracket it"
                elif lo > pv:
                    d = f"{'at least ' if hi != lo else ''}{lo - pv} longer"
                else:
                    d = f"{'at least ' if hi != lo else ''}{pv - hi} shorter"
                s += f" xHAP {ours} vs paper {pv} ({d})."
        return s


EXPERIMENT = Experiment("burst", "burst", "burst errors", run, needs_snr=True)
