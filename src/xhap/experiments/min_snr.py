"""Minimum SNR versus restoration threshold for the target effective PLR (fig.
snr_vs_threshold): the no-restoration baseline and every estimator, per MCS, in paper mode and
(optionally) deployable mode, as the mean and spread over seeds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..config import parse_mcs
from ..link.search import min_snr_single
from ..plotting import save_figure
from ..report import compare, paper
from ..report.figures import color
from ..report.html import para, section, table
from .base import BASELINE, Experiment, ReportContext, Table, nearest
from .runtime import Executor, Runtime, link_for

FLOOR = "_raw_floor"      # a pseudo-model: the SNR where the raw PLR reaches max_raw_plr


@dataclass(frozen=True)
class Curve:
    """Minimum SNR of one model (or the baseline) for one MCS and mode, per threshold."""

    mcs: str
    mode: str                        # "paper" | "deployable"
    model: str
    thresholds: tuple[float, ...]
    mean_db: tuple[float, ...]
    spread_db: tuple[float, ...]     # std over seeds (0 with one seed)
    per_seed_db: tuple[tuple[float, ...], ...]   # [threshold][seed]

    def at(self, T: float) -> tuple[float, float]:
        """(mean, spread) at the threshold nearest ``T``."""
        j = nearest(range(len(self.thresholds)), T, key=lambda j: self.thresholds[j])
        return self.mean_db[j], self.spread_db[j]

    def rows(self) -> list[dict]:
        return [{"threshold": T, "min_snr_db": m, "spread_db": s, "per_seed_db": list(p)}
                for T, m, s, p in zip(self.thresholds, self.mean_db, self.spread_db,
                                      self.per_seed_db)]


def search_one(rt: Runtime, name: str, link, threshold: float, mode: str,
               seed_index: int) -> float:
    """Min SNR of ``name`` on ``link`` for one seed: the experiments' search (``E.steps``,
    ``E.tol_db``) with restoration at ``threshold`` in ``mode``; the baseline restores
    nothing. Shared by the min-SNR, FEC-model and capacity experiments."""
    cfg, E = rt.cfg, rt.cfg.experiments
    search = dataclasses.replace(cfg.search, steps=E.steps, seeds=1, tol_db=E.tol_db)
    counter = None if name == BASELINE else rt.restorer(name).loss_counter(
        threshold, mode, E.steps, E.max_raw_plr)
    return min_snr_single(link, search, cfg.seed, seed_index, counter)


def point(rt: Runtime, name: str, mcs_item: str, mode: str, seed_index: int,
          thresholds: tuple) -> list[float]:
    """Min SNR of one estimator (or the baseline) for one seed, at every threshold."""
    cfg, E = rt.cfg, rt.cfg.experiments
    link = link_for(cfg, *parse_mcs(mcs_item))
    if name == BASELINE:
        return [search_one(rt, name, link, 0.0, mode, seed_index)] * len(thresholds)
    if name == FLOOR:           # where the raw PLR reaches max_raw_plr: no search goes below
        search = dataclasses.replace(cfg.search, steps=E.steps, seeds=1, tol_db=E.tol_db,
                                     target_plr=E.max_raw_plr)
        return [min_snr_single(link, search, cfg.seed, seed_index)] * len(thresholds)
    return [search_one(rt, name, link, T, mode, seed_index) for T in thresholds]


def run(rt: Runtime, executor: Executor | None = None, done=None) -> MinSnrResult:
    E = rt.cfg.experiments
    ex = executor or Executor(1)
    modes = ["paper"] + (["deployable"] if E.deployable else [])
    tasks, keys = [], []
    for m in E.min_snr_mcs:
        for mode in modes:
            ths = tuple(E.thresholds) if mode == "paper" else tuple(E.deployable_thresholds)
            for n in [BASELINE, *rt.names, FLOOR] if mode == "paper" else rt.names:
                for s in range(E.seeds):
                    tasks.append((n, m, mode, s, ths))
                    keys.append((m, mode, n, ths))
    vals = ex.map(point, rt.spec, tasks)
    groups: dict = {}
    for k, v in zip(keys, vals):
        groups.setdefault(k, []).append(v)
    curves, floors = [], {}
    for (m, mode, n, ths), per_seed in groups.items():
        if n == FLOOR:
            floors[m] = float(np.max(np.asarray(per_seed)[:, 0]))
            continue
        arr = np.asarray(per_seed)                     # [seeds, thresholds]
        sd = arr.std(axis=0, ddof=1) if arr.shape[0] > 1 else np.zeros(arr.shape[1])
        curves.append(Curve(m, mode, n, tuple(float(T) for T in ths),
                            tuple(float(x) for x in arr.mean(axis=0)),
                            tuple(float(x) for x in sd),
                            tuple(tuple(float(x) for x in arr[:, j]) for j in range(len(ths)))))
    return MinSnrResult(tuple(curves), rt.cfg.search.target_plr, floors, E.max_raw_plr,
                        E.tol_db)


@dataclass(frozen=True)
class MinSnrResult:
    key: ClassVar[str] = "min_snr"
    title: ClassVar[str] = "Minimum SNR versus restoration threshold (fig. snr_vs_threshold)"
    curves: tuple[Curve, ...] = ()
    target_plr: float = 1e-5
    # per MCS, the largest over seeds of the SNR at which the raw PLR falls to max_raw_plr:
    # the search counts every SNR below it as failing without restoring (the shortcut of
    # docs/experiments.md), so a minimum SNR at it is an upper bound, not a measurement
    raw_floor_db: dict = field(default_factory=dict)
    max_raw_plr: float = 0.02
    tol_db: float = 0.1

    def at_floor(self, mcs: str, value_db: float) -> bool:
        f = self.raw_floor_db.get(mcs)
        return f is not None and value_db <= f + self.tol_db

    @property
    def mcs_list(self) -> list[str]:
        return list(dict.fromkeys(c.mcs for c in self.curves))

    def models(self, mcs: str, mode: str = "paper") -> list[str]:
        return [c.model for c in self.curves if c.mcs == mcs and c.mode == mode]

    def curve(self, mcs: str, model: str, mode: str = "paper") -> Curve | None:
        return next((c for c in self.curves
                     if c.mcs == mcs and c.model == model and c.mode == mode), None)

    def to_json(self) -> dict:
        """{mcs: {"paper": {model: [rows]}, "deployable": {model: [rows]}}}."""
        out: dict = {}
        for c in self.curves:
            out.setdefault(c.mcs, {}).setdefault(c.mode, {})[c.model] = c.rows()
        for m, f in self.raw_floor_db.items():
            out.setdefault(m, {})["raw_floor_db"] = f
        return out

    def table(self) -> Table:
        rows = tuple((c.mcs, c.model, c.mode, T, m, s) for c in self.curves
                     for T, m, s in zip(c.thresholds, c.mean_db, c.spread_db))
        return Table("min_snr", ("mcs", "model", "mode", "threshold", "min_snr_db",
                                 "spread_db"), rows)

    def figures(self, out: Path) -> list[Path]:
        items = self.mcs_list

        def draw(axes):
            axes = np.atleast_1d(axes)
            for ax, mcs in zip(axes, items):
                for c in self.curves:
                    if c.mcs != mcs or c.mode != "paper":
                        continue
                    ax.errorbar(c.thresholds, c.mean_db, yerr=c.spread_db,
                                ls="--" if c.model == BASELINE else "-", marker="o", ms=3,
                                color=color(c.model), label=c.model, capsize=2)
                ax.set_title(f"{mcs} (paper mode)")
                ax.set_xlabel("restoration threshold T_thr (N)")
                ax.set_ylabel(f"minimum SNR for effective PLR {self.target_plr:g} (dB)")
                ax.grid(alpha=0.3)
            axes[0].legend(fontsize=7)

        return [save_figure(out / "snr_vs_threshold.png", draw, ncols=len(items),
                            size=(11, 4.2))]

    def section(self, ctx: ReportContext) -> str:
        T = ctx.headline_threshold
        parts = []
        for mcs in self.mcs_list:
            rows = []
            for n in self.models(mcs):
                mean, sd = self.curve(mcs, n).at(T)
                dep = self.curve(mcs, n, "deployable")
                pv = paper.min_snr(mcs, n, T)
                bound = "≤ " if n != BASELINE and self.at_floor(mcs, mean) else ""
                rows.append([n, f"{bound}{mean:.2f} ± {sd:.2f}",
                             "-" if dep is None else f"{dep.at(T)[0]:.2f}",
                             "-" if pv is None else f"{pv:.2f}",
                             "-" if pv is None else compare.versus(mean, pv, " dB")])
            parts.append(f"<h3>{mcs}, T_thr = {T:g} N</h3>" + table(
                ["model", "min SNR (dB, paper mode, mean ± std over seeds)",
                 "deployable mode (dB)", "paper (dB)", "difference"], rows))
        parts.append(para(self.summary(T)))
        floored = [m for m in self.mcs_list if any(
            self.at_floor(m, self.curve(m, n).at(T)[0]) for n in self.models(m) if n != BASELINE)]
        if floored:
            where = ", ".join(f"{m}: {self.raw_floor_db[m]:.2f} dB" for m in floored)
            parts.append(para(
                f"≤ marks a minimum SNR at the search's raw-loss floor (where the raw PLR "
                f"falls to {self.max_raw_plr:g}; {where}): "
                f"below it the search counts a point as failing without restoring, so those "
                f"estimators' true minimum SNR is at or below the value shown, and they cannot "
                f"be ranked against each other there (raise experiments.max_raw_plr to look "
                f"further, at a higher cost)."))
        return section(self.title, *parts)

    def summary(self, T: float) -> str:
        """The comparative sentences, each computed from the curves."""
        mcs = self.mcs_list[0] if self.mcs_list else None
        base = self.curve(mcs, BASELINE) if mcs else None
        if base is None:
            return ""
        b, bsd = base.at(T)
        pb = paper.min_snr(mcs, BASELINE, T)
        s = f"No-restoration baseline ({mcs}): {compare.versus(b, pb, ' dB')}"
        if pb is not None:
            s += (f", a difference {compare.spread_phrase(b - pb, bsd)}; the FEC heuristic is "
                  f"calibrated to the paper's {pb:.2f} dB (docs/link-model.md)")
        s += "."
        gains = {n: b - self.curve(mcs, n).at(T)[0] for n in self.models(mcs) if n != BASELINE}
        if gains:
            top = compare.best(gains, lower_is_better=False)
            g, gsd = gains[top], compare.combined(bsd, self.curve(mcs, top).at(T)[1])
            s += (f" Largest gain over the baseline at {T:g} N: <b>{top}</b>, "
                  f"{compare.more_or_less(g, ' dB', 'less SNR', 'more SNR')} needed "
                  f"({'beyond' if g > gsd else 'not beyond'} the combined seed spread "
                  f"{gsd:.2f} dB).")
            if "xhap" in gains and paper.min_snr(mcs, "xhap", T) is not None and pb is not None:
                pg = pb - paper.min_snr(mcs, "xhap", T)
                s += (f" xHAP gains {gains['xhap']:.2f} dB (paper {pg:.2f} dB); the gain "
                      f"follows the estimator's restoration rate at {T:g} N on our data.")
        other = self.mcs_list[1] if len(self.mcs_list) > 1 else None
        if other and self.curve(other, BASELINE):
            d = self.curve(other, BASELINE).at(T)[0] - b
            s += (f" Without restoration {other} needs "
                  f"{compare.more_or_less(d, ' dB')} than {mcs}")
            if "xhap" in gains and self.curve(other, "xhap"):
                dx = self.curve(other, "xhap").at(T)[0] - self.curve(mcs, "xhap").at(T)[0]
                s += f", with xHAP {compare.more_or_less(dx, ' dB')}"
                if paper.XHAP_16QAM_EXTRA_DB is not None and other.startswith("16qam"):
                    s += f" (paper: about {paper.XHAP_16QAM_EXTRA_DB:.0f} dB more with xHAP)"
            s += "."
        return s


EXPERIMENT = Experiment("min-snr", "min_snr", "minimum SNR versus restoration threshold", run)
