"""The minimum SNR and the coverage under both FEC models, side by side with the paper's: the
heuristic gain of the paper's reading (from :mod:`.min_snr`) and the 5G NR LDPC BLER table
(``link.fec.model = "nr-ldpc"``, :mod:`xhap.link.nr_ldpc`), for every MCS of ``min_snr_mcs``
that has a table, at ``restoration.coverage`` (paper mode), mean over the seeds.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..config import parse_mcs
from ..coverage.budget import d_max
from ..errors import XhapError
from ..link import nr_ldpc
from ..link.search import LO_BOUND_REASON, at_lo_bound
from ..report import compare, paper
from ..report.html import para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .min_snr import search_one
from .runtime import Executor, Runtime, link_for

OTHER = {"heuristic": "nr-ldpc", "nr-ldpc": "heuristic"}


def point(rt: Runtime, name: str, mcs_item: str, fec: str, seed_index: int) -> float:
    link = link_for(rt.cfg, *parse_mcs(mcs_item))
    link = dataclasses.replace(link, fec=dataclasses.replace(link.fec, model=fec))
    return search_one(rt, name, link, rt.cfg.restoration.coverage, "paper",
                      seed_index)


def points(rt: Runtime, name: str, seed_index: int, pairs: tuple) -> list[float]:
    """:func:`point` for each ``(mcs, fec)`` of ``pairs``, in one process."""
    return [point(rt, name, m, f, seed_index) for m, f in pairs]


def _has_table(mcs_item: str, k: int) -> bool:
    try:
        nr_ldpc.table_for(*parse_mcs(mcs_item), k)
    except XhapError:
        return False
    return True


def run(rt: Runtime, executor: Executor | None = None, done=None) -> FecModelsResult:
    cfg, E = rt.cfg, rt.cfg.experiments
    R = rt.cfg.restoration
    ex = executor or Executor(1)
    own = cfg.link.fec.model
    # the built-in model the min-SNR experiment did not search (both, under a third model)
    search = [OTHER[own]] if own in OTHER else list(OTHER)
    ms = done["min_snr"]
    items = [m for m in E.min_snr_mcs if _has_table(m, cfg.link.packet_bits)]
    names = [BASELINE, *rt.names]
    # one task per receiver and seed (the costly ones first): its searches under every MCS
    # and FEC model meet the same chained losses, which the restorer keeps (min_snr.points)
    pairs = tuple((m, f) for f in search for m in items)
    tasks = [(n, s, pairs) for n in [*rt.names, BASELINE] for s in range(E.seeds)]
    vals = ex.map(points, rt.spec, tasks)
    got: dict = {}
    for (n, _s, _p), vs in zip(tasks, vals):
        for (m, f), v in zip(pairs, vs):
            got.setdefault((f, m, n), []).append(v)
    rows = {}
    for m in items:
        for n in names:
            snr = {f: float(np.mean(got[(f, m, n)])) for f in search}
            # a value at search.lo_db is a bound (the target is met at the search's lower end)
            bound = {f: any(at_lo_bound(v, cfg.search) for v in got[(f, m, n)])
                     for f in search}
            if own in OTHER:                     # reused from the min-SNR experiment
                snr[own] = ms.curve(m, n).at(R.coverage)[0]
                bound[own] = ms.bounded(m, n, R.coverage)
            rows[(m, n)] = Row(snr["heuristic"], snr["nr-ldpc"],
                               d_max(snr["heuristic"], cfg.coverage),
                               d_max(snr["nr-ldpc"], cfg.coverage),
                               bound["heuristic"], bound["nr-ldpc"])
    return FecModelsResult(tuple(items), R.coverage, cfg.search.target_plr, rows)


@dataclass(frozen=True)
class Row:
    heuristic_db: float
    nr_ldpc_db: float
    heuristic_dmax_m: float
    nr_ldpc_dmax_m: float
    # the min SNR is search.lo_db (an upper bound; d_max then a lower bound)
    heuristic_at_lo_bound: bool = False
    nr_ldpc_at_lo_bound: bool = False

    @property
    def bounded(self) -> bool:
        return self.heuristic_at_lo_bound or self.nr_ldpc_at_lo_bound


@dataclass(frozen=True)
class FecModelsResult:
    key: ClassVar[str] = "fec_models"
    title: ClassVar[str] = "Minimum SNR and coverage under both FEC models"
    mcs_list: tuple[str, ...] = ()
    threshold: float = 0.1
    target_plr: float = 1e-5
    rows: dict = field(default_factory=dict)            # (mcs, model) -> Row

    def to_json(self) -> dict:
        out: dict = {"threshold": self.threshold, "target_plr": self.target_plr, "mcs": {}}
        for (m, n), r in self.rows.items():
            out["mcs"].setdefault(m, {})[n] = dataclasses.asdict(r)
        if any(r.bounded for r in self.rows.values()):
            out["bound"] = LO_BOUND_REASON
        return out

    def table(self) -> Table:
        return Table("fec_models", ("mcs", "model", "heuristic_db", "nr_ldpc_db",
                                    "heuristic_dmax_m", "nr_ldpc_dmax_m"),
                     tuple((m, n, r.heuristic_db, r.nr_ldpc_db, r.heuristic_dmax_m,
                            r.nr_ldpc_dmax_m) for (m, n), r in self.rows.items()))

    def figures(self, out: Path) -> list[Path]:
        return []

    def section(self, ctx: ReportContext) -> str:
        if not self.rows:
            return section(self.title, para("No MCS of experiments.min_snr_mcs has an NR-LDPC "
                                             "BLER table (scripts/nr_ldpc_bler.py)."))
        body = []
        for m in self.mcs_list:
            rows = []
            for (mm, n), r in self.rows.items():
                if mm != m:
                    continue
                pv = paper.min_snr(m, n, self.threshold)
                le_h, le_n = ("≤ " if b else "" for b in (r.heuristic_at_lo_bound,
                                                          r.nr_ldpc_at_lo_bound))
                ge_h, ge_n = ("≥ " if b else "" for b in (r.heuristic_at_lo_bound,
                                                          r.nr_ldpc_at_lo_bound))
                rows.append([n, f"{le_h}{r.heuristic_db:.2f}", f"{le_n}{r.nr_ldpc_db:.2f}",
                             "-" if pv is None else f"{pv:.2f}",
                             f"{ge_h}{r.heuristic_dmax_m:.0f}", f"{ge_n}{r.nr_ldpc_dmax_m:.0f}"])
            body.append(f"<h3>{m}</h3>" + table(
                ["model", "min SNR, heuristic FEC (dB)", "min SNR, 5G NR LDPC (dB)",
                 "paper (dB)", "d_max heuristic (m)", "d_max NR LDPC (m)"], rows))
        parts = [para(self.summary())]
        if any(r.bounded for r in self.rows.values()):
            parts.append(para(f"≤ (and ≥ for d_max): {LO_BOUND_REASON}. There the true "
                              f"minimum SNR is at or below the value shown."))
        return section(self.title, "".join(body), *parts)

    def summary(self) -> str:
        m = self.mcs_list[0]
        base = self.rows[(m, BASELINE)]
        mine = {n: r for (mm, n), r in self.rows.items() if mm == m and n != BASELINE}
        if not mine:
            return ""
        shift = base.heuristic_db - base.nr_ldpc_db
        ldpc = {n: r.nr_ldpc_db for n, r in mine.items()}
        best = compare.leaders(ldpc, lower_is_better=True)
        heur = {n: r.heuristic_db for n, r in mine.items()}
        heur_gain = base.heuristic_db - min(heur.values())
        ldpc_least = "at least " if any(mine[n].nr_ldpc_at_lo_bound for n in best) else ""
        heur_least = "at least " if any(mine[n].heuristic_at_lo_bound for n in
                                        compare.leaders(heur, lower_is_better=True)) else ""
        return (f"{m}, T = {self.threshold:g} N, effective PLR {self.target_plr:g}: with the 5G "
                f"NR LDPC code the baseline needs {base.nr_ldpc_db:.2f} dB, "
                f"{abs(shift):.2f} dB {'less' if shift > 0 else 'more'} than under the "
                f"heuristic gain ({base.heuristic_db:.2f} dB, calibrated to the paper's "
                f"30.82 dB). Restoration buys {ldpc_least}"
                f"{base.nr_ldpc_db - min(ldpc.values()):.2f} dB at best under NR LDPC "
                f"({compare.names_phrase(best)}), {heur_least}{heur_gain:.2f} dB at best under "
                f"the heuristic.")


EXPERIMENT = Experiment("fec-models", "fec_models", "both FEC models", run, ("min_snr",),
                        needs_snr=True)
