"""Effective PLR versus restoration threshold under the configured loss model (any
:class:`~xhap.link.loss.LossModel`: the SNR-driven link at ``experiments.mcs_snrs_db[0]``,
Gilbert-Elliott, a recorded loss log).

The experiments of the paper search or sweep the mean SNR and need an SNR-driven model; this
one asks only which packets are lost, so it is the one ``xhap reproduce`` runs in their place
under a model that is not (and ``xhap experiment losses`` under any).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..link.loss import loss_model
from ..plotting import save_figure
from ..report.figures import FLOOR, color
from ..report.html import para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .runtime import Executor, Runtime


def _bursts(lost: np.ndarray) -> np.ndarray:
    """Lengths of the runs of consecutive lost steps."""
    if lost.size == 0:
        return np.zeros(0, np.int64)
    cut = np.flatnonzero(np.diff(lost) != 1) + 1
    return np.diff(np.concatenate([[0], cut, [lost.size]]))


def point(rt: Runtime, name: str, mode: str) -> dict:
    cfg, E = rt.cfg, rt.cfg.experiments
    R = rt.cfg.restoration
    model = loss_model(cfg.link)
    snr = E.mcs_snrs_db[0] if model.snr_driven else None
    lost = model.lost_steps(E.sweep_steps, cfg.seed, "losses", snr)
    raw = lost.size / E.sweep_steps
    runs = _bursts(lost)
    out = {"raw_plr": raw, "mean_burst": float(runs.mean()) if runs.size else 0.0,
           "max_burst": int(runs.max()) if runs.size else 0}
    if name == BASELINE:
        return {**out, "effective_plr": [raw] * len(R.mcs)}
    k, restored = rt.restorer(name).count(lost, list(R.mcs), mode)
    return {**out, "effective_plr": [(k - r) / E.sweep_steps for r in restored]}


@dataclass(frozen=True)
class Row:
    model: str
    mode: str
    raw_plr: float
    mean_burst: float
    max_burst: int
    effective_plr: tuple[float, ...]


def run(rt: Runtime, executor: Executor | None = None, done=None) -> LossesResult:
    E = rt.cfg.experiments
    R = rt.cfg.restoration
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks = [(n, mode) for mode in modes for n in [BASELINE, *rt.names]
             if not (n == BASELINE and mode != "paper")]
    vals = ex.map(point, rt.spec, tasks)
    rows = tuple(Row(n, mode, float(v["raw_plr"]), float(v["mean_burst"]), int(v["max_burst"]),
                     tuple(float(x) for x in v["effective_plr"]))
                 for (n, mode), v in zip(tasks, vals))
    m = loss_model(rt.cfg.link)
    return LossesResult(rt.cfg.link.loss.model,
                        float(E.mcs_snrs_db[0]) if m.snr_driven else None,
                        tuple(R.mcs), E.sweep_steps, rt.cfg.search.target_plr, rows)


@dataclass(frozen=True)
class LossesResult:
    key: ClassVar[str] = "losses"
    title: ClassVar[str] = "Effective PLR under the configured loss model"
    loss_model: str = "snr"
    snr_db: float | None = None
    thresholds: tuple[float, ...] = ()
    steps: int = 0
    target_plr: float = 1e-5
    rows: tuple[Row, ...] = ()

    def to_json(self) -> dict:
        return {"loss_model": self.loss_model, "snr_db": self.snr_db,
                "thresholds": list(self.thresholds), "steps": self.steps,
                "target_plr": self.target_plr,
                "rows": [{"model": r.model, "mode": r.mode, "raw_plr": r.raw_plr,
                          "mean_burst": r.mean_burst, "max_burst": r.max_burst,
                          "effective_plr": list(r.effective_plr)} for r in self.rows]}

    def table(self) -> Table:
        return Table("losses", ("model", "mode", "raw_plr", "mean_burst", "max_burst",
                                *[f"eff_plr_T{T:g}" for T in self.thresholds]),
                     tuple((r.model, r.mode, r.raw_plr, r.mean_burst, r.max_burst,
                            *r.effective_plr) for r in self.rows))

    def figures(self, out: Path) -> list[Path]:
        def draw(ax):
            for r in self.rows:
                if r.mode == "paper":
                    ax.semilogy(self.thresholds, np.maximum(r.effective_plr, FLOOR),
                                color=color(r.model), label=r.model)
            ax.axhline(self.target_plr, color="k", lw=0.8, ls=":")
            ax.set_xlabel("restoration threshold T_thr (N)")
            ax.set_ylabel("effective PLR")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)

        return [save_figure(out / "losses.png", draw)]

    def best_at(self, t_index: int) -> tuple[str, float] | None:
        """The restoring receiver (paper mode) with the lowest effective PLR at threshold
        ``t_index``, and that PLR; None when there is none."""
        rs = [r for r in self.rows if r.mode == "paper" and r.model != BASELINE]
        if not rs:
            return None
        b = min(rs, key=lambda r: r.effective_plr[t_index])
        return b.model, b.effective_plr[t_index]

    def section(self, ctx: ReportContext) -> str:
        rows = [[r.model, r.mode, f"{r.raw_plr:.2e}", f"{r.mean_burst:.2f}", str(r.max_burst),
                 *[f"{v:.2e}" for v in r.effective_plr]] for r in self.rows]
        head = ["model", "mode", "raw PLR", "mean burst", "longest burst",
                *[f"T = {T:g} N" for T in self.thresholds]]
        where = (f"the SNR-driven link at {self.snr_db:g} dB" if self.snr_db is not None
                 else f"loss model {self.loss_model}")
        text = f"{self.steps:,} packets under {where}. "
        T = ctx.headline_threshold
        if T in self.thresholds and (b := self.best_at(self.thresholds.index(T))):
            base = next(r.raw_plr for r in self.rows if r.model == BASELINE)
            text += (f"At T_thr = {T:g} N the lowest effective PLR is {b[0]}'s, {b[1]:.2e} "
                     f"(raw {base:.2e}).")
        return section(self.title, table(head, rows), para(text))


EXPERIMENT = Experiment("losses", "losses", "effective PLR under the configured loss model",
                        run, optional=True)
