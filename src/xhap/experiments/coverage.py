"""Coverage probability versus cell-edge distance and d_max at the coverage target (fig.
cell-edge), from the minimum SNRs of :mod:`.min_snr` (first MCS, paper mode, at
``restoration.coverage``) through the 3GPP TR 38.901 UMa budget.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from ..coverage.budget import coverage_curve, d_max
from ..plotting import save_figure
from ..report import compare, paper
from ..report.figures import color
from ..report.html import para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .runtime import Runtime


@dataclass(frozen=True)
class Row:
    snr_req_db: float
    d_max_m: float
    distance_m: tuple[float, ...]
    p_cov: tuple[float, ...]
    gain_vs_baseline: float
    at_limit: bool = False            # d_max is the search limit (coverage.d_max_m): a bound


def run(rt: Runtime, executor=None, done=None) -> CoverageResult:
    cfg = rt.cfg
    T = cfg.restoration.coverage
    ms = done["min_snr"]
    mcs = ms.mcs_list[0]
    rows = {}
    for name in ms.models(mcs):
        snr = ms.curve(mcs, name).at(T)[0]
        d, p = coverage_curve(snr, cfg.coverage)
        rows[name] = (snr, d_max(snr, cfg.coverage), tuple(d.tolist()), tuple(p.tolist()))
    base = rows.get(BASELINE, (0, None))[1]
    out = {n: Row(s, dm, d, p, (dm / base - 1.0) if base else float("nan"),
                  dm >= cfg.coverage.d_max_m) for n, (s, dm, d, p) in rows.items()}
    return CoverageResult(mcs, T, cfg.coverage.target, out)


def optional_nlos_dmax(cov) -> dict[str, float]:
    """d_max of the paper's own minimum SNRs under the optional NLOS formula (the reading its
    d_max figures suggest), computed, not quoted."""
    opt = dataclasses.replace(cov, nlos_model="optional")
    return {n: d_max(v, opt) for n, v in paper.MIN_SNR_QPSK_T01.items() if n in paper.COVERAGE_DMAX}


@dataclass(frozen=True)
class CoverageResult:
    key: ClassVar[str] = "coverage"
    title: ClassVar[str] = "Coverage versus cell-edge distance (fig. cell-edge)"
    mcs: str = ""
    threshold: float = 0.1
    target: float = 0.99
    models: dict = field(default_factory=dict)      # name -> Row

    def to_json(self) -> dict:
        return {"mcs": self.mcs, "threshold": self.threshold, "target": self.target,
                "models": {n: {"snr_req_db": r.snr_req_db, "d_max_m": r.d_max_m,
                               "distance_m": list(r.distance_m), "p_cov": list(r.p_cov),
                               "gain_vs_baseline": r.gain_vs_baseline,
                               "d_max_at_search_limit": r.at_limit}
                           for n, r in self.models.items()}}

    def table(self) -> Table:
        return Table("coverage", ("model", "snr_req_db", "d_max_m"),
                     tuple((n, r.snr_req_db, r.d_max_m) for n, r in self.models.items()))

    def figures(self, out: Path) -> list[Path]:
        def draw(ax):
            for name, r in self.models.items():
                ax.semilogx(r.distance_m, r.p_cov, color=color(name),
                            label=f"{name}: {r.snr_req_db:.1f} dB, d_max {r.d_max_m:.0f} m")
            ax.axhline(self.target, color="k", ls=":", lw=0.8)
            ax.set_xlabel("cell-edge distance (m)")
            ax.set_ylabel("coverage probability")
            ax.set_title(f"T_thr = {self.threshold} N, {self.mcs}")
            ax.set_ylim(0.5, 1.005)
            ax.set_xlim(20, 2000)
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)

        return [save_figure(out / "cell_edge.png", draw, size=(7, 4.5))]

    def section(self, ctx: ReportContext) -> str:
        rows = [[n, f"{r.snr_req_db:.2f}",
                 f">= {r.d_max_m:.0f} (search limit)" if r.at_limit else f"{r.d_max_m:.1f}",
                 f"{100 * r.gain_vs_baseline:+.0f} %", f"{paper.COVERAGE_DMAX.get(n, '-')}"]
                for n, r in self.models.items()]
        return section(self.title, table(["model", "SNR_req (dB)",
                                          f"d_max at p_cov {self.target:g} (m)", "vs baseline",
                                          "paper d_max (m)"], rows),
                       para(self.summary(ctx.cfg.coverage)))

    def summary(self, cov) -> str:
        parts = []
        for n, pv in paper.COVERAGE_DMAX.items():
            if n in self.models:
                parts.append(f"{n} {compare.versus(self.models[n].d_max_m, pv, ' m', '{:.1f}')}")
        if not parts:
            return ""
        s = "d_max: " + "; ".join(parts) + "."
        gains = {n: r.gain_vs_baseline for n, r in self.models.items() if n != BASELINE}
        if gains and BASELINE in self.models:
            top = compare.best(gains, lower_is_better=False)
            s += (f" Widest coverage with restoration: <b>{top}</b>, "
                  f"{100 * gains[top]:+.0f} % over the baseline (paper, xHAP: "
                  f"{100 * paper.COVERAGE_GAIN:+.0f} %).")
        nlos = "standard" if cov.nlos_model == "standard" else "optional"
        s += (f" d_max follows from the minimum SNRs above through the 3GPP UMa budget with the "
              f"{nlos} NLOS formula (coverage.nlos_model).")
        if cov.nlos_model == "standard":
            opt = optional_nlos_dmax(cov)
            s += (" The optional formula, which the paper's numbers suggest it used, turns the "
                  "paper's own minimum SNRs into " + ", ".join(
                      f"{paper.MIN_SNR_QPSK_T01[n]:.2f} dB -> {d:.1f} m (paper "
                      f"{paper.COVERAGE_DMAX[n]:.1f} m)" for n, d in opt.items()) +
                  " (docs/link-model.md).")
        return s


EXPERIMENT = Experiment("coverage", "coverage", "coverage versus cell-edge distance", run,
                        needs=("min_snr",), needs_snr=True)
