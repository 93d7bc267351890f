"""Effective PLR versus restoration threshold for several MCSs at fixed SNRs (fig. MCS_all)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..config import parse_mcs
from ..link.loss import loss_model
from ..plotting import save_figure
from ..report import paper
from ..report.figures import FLOOR, color
from ..report.html import WHY_DATA, para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .runtime import Executor, Runtime, link_for


@dataclass(frozen=True)
class Point:
    model: str
    mcs: str
    snr_db: float
    mode: str
    raw_plr: float
    effective_plr: tuple[float, ...]     # per threshold


def point(rt: Runtime, name: str, mcs_item: str, snr_db: float, mode: str) -> dict:
    cfg, E = rt.cfg, rt.cfg.experiments
    R = rt.cfg.restoration
    link = link_for(cfg, *parse_mcs(mcs_item))
    lost = loss_model(link).lost_steps(E.sweep_steps, cfg.seed, "mcs", snr_db)   # streamed
    raw = lost.size / E.sweep_steps
    if name == BASELINE:
        return {"raw_plr": raw, "effective_plr": [raw] * len(R.mcs)}
    k, restored = rt.restorer(name).count(lost, list(R.mcs), mode)
    return {"raw_plr": raw, "effective_plr": [(k - r) / E.sweep_steps for r in restored]}


def run(rt: Runtime, executor: Executor | None = None, done=None) -> McsResult:
    E = rt.cfg.experiments
    R = rt.cfg.restoration
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks = [(n, m, s, mode) for s in E.mcs_snrs_db for m in E.mcs_list for mode in modes
             for n in [BASELINE, *rt.names] if not (n == BASELINE and mode != "paper")]
    vals = ex.map(point, rt.spec, tasks)
    pts = tuple(Point(n, m, float(s), mode, float(v["raw_plr"]),
                      tuple(float(x) for x in v["effective_plr"]))
                for (n, m, s, mode), v in zip(tasks, vals))
    return McsResult(tuple(R.mcs), E.sweep_steps, rt.cfg.search.target_plr, pts)


@dataclass(frozen=True)
class McsResult:
    key: ClassVar[str] = "mcs"
    title: ClassVar[str] = "Effective PLR versus threshold and MCS (fig. MCS_all)"
    thresholds: tuple[float, ...] = ()
    steps: int = 0
    target_plr: float = 1e-5
    points: tuple[Point, ...] = ()

    def smallest_threshold(self, p: Point) -> float | None:
        """The smallest threshold at which ``p`` meets the target (None: never)."""
        ok = [T for T, v in zip(self.thresholds, p.effective_plr) if v <= self.target_plr]
        return min(ok) if ok else None

    def to_json(self) -> dict:
        return {"thresholds": list(self.thresholds), "steps": self.steps,
                "target_plr": self.target_plr,
                "points": [{"model": p.model, "mcs": p.mcs, "snr_db": p.snr_db, "mode": p.mode,
                            "raw_plr": p.raw_plr, "effective_plr": list(p.effective_plr)}
                           for p in self.points]}

    def table(self) -> Table:
        return Table("mcs", ("model", "mcs", "snr_db", "mode", "raw_plr",
                             *[f"eff_plr_T{T:g}" for T in self.thresholds]),
                     tuple((p.model, p.mcs, p.snr_db, p.mode, p.raw_plr, *p.effective_plr)
                           for p in self.points))

    def figures(self, out: Path) -> list[Path]:
        snrs = sorted({p.snr_db for p in self.points})
        styles = ["-", "--", ":", "-."]
        mcs_names = list(dict.fromkeys(p.mcs for p in self.points))

        def draw(axes):
            for ax, s in zip(np.atleast_1d(axes), snrs):
                for p in self.points:
                    if p.snr_db != s or p.mode != "paper":
                        continue
                    ax.semilogy(self.thresholds, np.maximum(p.effective_plr, FLOOR),
                                color=color(p.model), ls=styles[mcs_names.index(p.mcs) % 4],
                                label=f"{p.model} {p.mcs}")
                ax.axhline(self.target_plr, color="k", lw=0.8, ls=":")
                ax.set_title(f"SNR = {s:g} dB")
                ax.set_xlabel("restoration threshold T_thr (N)")
                ax.set_ylabel("effective PLR")
                ax.grid(alpha=0.3)
            np.atleast_1d(axes)[0].legend(fontsize=5, ncol=2)

        return [save_figure(out / "mcs_all.png", draw, ncols=len(snrs), size=(12, 4.5))]

    def section(self, ctx: ReportContext) -> str:
        rows = []
        for p in self.points:
            t = self.smallest_threshold(p)
            rows.append([p.model, p.mcs, f"{p.snr_db:g}", p.mode, f"{p.raw_plr:.2e}",
                         f"{t:g}" if t is not None else "not met"])
        return section(self.title, table(["model", "MCS", "SNR (dB)", "mode", "raw PLR",
                                          f"smallest T_thr meeting {self.target_plr:g} (N)"],
                                         rows), para(self.summary()))

    def summary(self) -> str:
        """Paper's thresholds beside ours, for each (SNR, MCS) case the paper states."""
        parts = []
        for (snr, mcs), theirs in paper.MCS_THRESHOLD.items():
            ours = []
            for n, pv in theirs.items():
                p = next((q for q in self.points if q.model == n and q.mcs == mcs
                          and q.snr_db == snr and q.mode == "paper"), None)
                if p is None:
                    continue
                t = self.smallest_threshold(p)
                at = ("not met" if t is None else
                      f"<= {t:g} N" if t == min(self.thresholds) else f"{t:g} N")
                ours.append(f"{n} {at} (paper "
                            f"{'never' if pv is None else f'~{pv:g} N'})")
            if ours:
                parts.append(f"at {snr:g} dB {mcs}: " + ", ".join(ours))
        s = ("Smallest threshold meeting the target, ours vs the paper's: " + "; ".join(parts)
             + ". ") if parts else ""
        return s + (f"Our thresholds follow each estimator's error distribution on the "
                    f"simulated traces (Table II above); {WHY_DATA}.")


EXPERIMENT = Experiment("mcs", "mcs", "effective PLR versus threshold and MCS", run, needs_snr=True)
