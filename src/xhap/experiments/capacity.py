"""Network capacity: admitted haptic users versus bandwidth in a UMa cell (fig. network_capacity).

The paper leaves the resource model open; ours (``capacity_model = "uma-drops"``,
docs/experiments.md):

1. **Requirements, once per receiver.** s_c, the minimum mean SNR at which the effective PLR
   meets ``search.target_plr`` with c = 1 .. L_div diversity copies (the min-SNR search of
   :mod:`xhap.link.search`, restoration at ``capacity_threshold``, averaged over the seeds);
   infinite where c copies do not reach the target below ``search.hi_db``.
2. **Drops.** ``capacity_drops`` times, ``capacity_users`` users uniform over the area of a disc
   (``coverage.d_min_m`` .. ``capacity_radius_m``) around the base station, each LOS with the
   TR 38.901 UMa probability and with its own log-normal shadowing; mean SNR from the link
   budget of :mod:`xhap.coverage` (``Ptx + G - PL(d) - X - N``).
3. **Admission.** Each user takes the fewest copies c with SNR_u >= s_c (none: outage, not
   admitted). A copy of an N_b-bit packet costs ceil(N_b / eta) resource elements per 1 ms
   (eta = b(M) R); a band B holds B x 1 ms of them. Admitted = the most users whose copies fit,
   i.e. the cheapest first.
4. Mean over drops with a 95 % Student-t interval, per receiver and bandwidth.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..config import rng_for
from ..coverage.budget import noise_floor_dbm
from ..coverage.uma import los_probability, pathloss_los, pathloss_nlos
from ..errors import XhapError
from ..plotting import save_figure
from ..report import compare, paper
from ..report.figures import color
from ..report.html import para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .min_snr import search_one
from .runtime import Executor, Runtime


def res_per_copy(link) -> int:
    """Resource elements of one copy of one packet: ceil(N_b / eta)."""
    return math.ceil(link.packet_bits / link.spectral_efficiency)


def requirement(rt: Runtime, name: str, copies: int, seed_index: int) -> float:
    """Minimum mean SNR (dB) of ``name`` (or the baseline) with ``copies`` diversity copies,
    one seed; ``inf`` where the target is not reached below ``search.hi_db``."""
    link = dataclasses.replace(rt.cfg.link, l_div=copies)
    try:
        return search_one(rt, name, link, rt.cfg.experiments.capacity_threshold, "paper",
                          seed_index)
    except XhapError:                       # not reached even at search.hi_db
        return math.inf


def copies_needed(snrs: np.ndarray, req_db) -> np.ndarray:
    """[users] the fewest copies c whose requirement ``req_db[c-1]`` each SNR meets; 0 for a
    user no copy count serves (outage)."""
    ok = snrs[:, None] >= np.asarray(req_db, dtype=np.float64)[None, :]     # [users, copies]
    return np.where(ok.any(axis=1), ok.argmax(axis=1) + 1, 0)


def drop_snrs(cfg, drop: int) -> np.ndarray:
    """[capacity_users] mean SNR (dB) of the users of one drop (seeded by the drop index)."""
    E, cov = cfg.experiments, cfg.coverage
    rng = rng_for(cfg.seed, "capacity-drop", drop)
    n = E.capacity_users
    r0, r1 = cov.d_min_m, E.capacity_radius_m
    d = np.sqrt(rng.uniform(r0 * r0, r1 * r1, n))          # uniform over the annulus' area
    los = rng.random(n) < los_probability(d, cov.h_ut_m)
    pl = np.where(los, pathloss_los(d, cov.fc_ghz, cov.h_bs_m, cov.h_ut_m),
                  pathloss_nlos(d, cov.fc_ghz, cov.h_bs_m, cov.h_ut_m, cov.nlos_model))
    shadow = rng.standard_normal(n) * np.where(los, cov.sigma_los_db, cov.sigma_nlos_db)
    return (cov.ptx_dbm + cov.gtx_dbi + cov.grx_dbi - pl - shadow) - noise_floor_dbm(cov)


def admitted(snrs: np.ndarray, req_db, bandwidth_hz: float, per_copy: int) -> int:
    """The most users of one drop whose copies fit the band: each takes the fewest copies whose
    requirement its SNR meets (``req_db[c-1]`` for c copies), the cheapest admitted first."""
    copies = copies_needed(snrs, req_db)
    cost = np.sort(copies[copies > 0]) * per_copy
    return int(np.searchsorted(np.cumsum(cost), bandwidth_hz * 1e-3, side="right"))


def interval95(x: np.ndarray) -> float:
    """Half-width of the 95 % Student-t interval of the mean of ``x`` (0 for one value)."""
    from scipy.stats import t

    if x.size < 2:
        return 0.0
    return float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))


def run(rt: Runtime, executor: Executor | None = None, done=None) -> CapacityResult:
    cfg, E = rt.cfg, rt.cfg.experiments
    ex = executor or Executor(1)
    link = cfg.link
    per_copy = res_per_copy(link)
    names = [BASELINE, *rt.names]
    tasks = [(n, c, s) for n in names for c in range(1, link.l_div + 1)
             for s in range(E.seeds)]
    vals = ex.map(requirement, rt.spec, tasks)
    per: dict = {}
    for (n, c, _s), v in zip(tasks, vals):
        per.setdefault((n, c), []).append(v)
    drops = [drop_snrs(cfg, k) for k in range(E.capacity_drops)]
    models = {}
    for n in names:
        req = tuple(float(np.mean(per[(n, c)])) for c in range(1, link.l_div + 1))
        counts = np.array([[admitted(s, req, b * 1e6, per_copy) for b in
                            E.capacity_bandwidths_mhz] for s in drops], dtype=np.float64)
        served = float(np.mean([(copies_needed(s, req) > 0).mean() for s in drops]))
        models[n] = Row(req, tuple(float(x) for x in counts.mean(axis=0)),
                        tuple(interval95(counts[:, j]) for j in range(counts.shape[1])), served)
    return CapacityResult(tuple(E.capacity_bandwidths_mhz), E.capacity_threshold,
                          E.capacity_model, per_copy, E.steps, cfg.search.target_plr,
                          link.packet_bits, E.capacity_radius_m, E.capacity_users,
                          E.capacity_drops, models)


@dataclass(frozen=True)
class Row:
    min_snr_per_copies_db: tuple[float, ...]     # s_c for c = 1 .. L_div
    admitted: tuple[float, ...]                  # mean over drops, per bandwidth
    ci95: tuple[float, ...]                      # half-width of the 95 % interval
    served: float                                # share of users some copy count covers


@dataclass(frozen=True)
class CapacityResult:
    key: ClassVar[str] = "capacity"
    title: ClassVar[str] = "Network capacity (fig. network_capacity)"
    bandwidths_mhz: tuple[float, ...] = ()
    threshold: float = 0.1
    resource_model: str = ""
    res_per_copy: int = 0
    steps: int = 0
    target_plr: float = 1e-5
    packet_bits: int = 256
    radius_m: float = 0.0
    users: int = 0
    drops: int = 0
    models: dict = field(default_factory=dict)     # name -> Row

    def to_json(self) -> dict:
        def num(x):
            return None if math.isinf(x) else x

        return {"bandwidths_mhz": list(self.bandwidths_mhz), "threshold": self.threshold,
                "resource_model": self.resource_model, "res_per_copy": self.res_per_copy,
                "steps": self.steps, "target_plr": self.target_plr, "radius_m": self.radius_m,
                "users_per_drop": self.users, "drops": self.drops,
                "models": {n: {"min_snr_per_copies_db": [num(x) for x in
                                                         r.min_snr_per_copies_db],
                               "admitted": list(r.admitted), "ci95": list(r.ci95),
                               "served": r.served}
                           for n, r in self.models.items()}}

    def table(self) -> Table:
        return Table("capacity", ("model", *[f"users_{w:g}MHz" for w in self.bandwidths_mhz],
                                  *[f"ci95_{w:g}MHz" for w in self.bandwidths_mhz]),
                     tuple((n, *r.admitted, *r.ci95) for n, r in self.models.items()))

    def figures(self, out: Path) -> list[Path]:
        def draw(ax):
            for name, r in self.models.items():
                ax.errorbar(self.bandwidths_mhz, r.admitted, yerr=r.ci95, marker="o",
                            capsize=3, color=color(name),
                            ls="--" if name == BASELINE else "-", label=name)
            bw = max(self.bandwidths_mhz) if self.bandwidths_mhz else 20.0
            base = paper.CAPACITY["baseline_30db_users"]
            ax.scatter([bw, bw], [base, base * (1 + paper.CAPACITY["xhap_gain"])],
                       marker="x", color="k", zorder=5, label="paper (baseline, xHAP)")
            ax.set_xlabel("bandwidth (MHz)")
            ax.set_ylabel("admitted haptic users (mean over drops, 95 % CI)")
            ax.set_title(f"UMa cell r = {self.radius_m:g} m, T_thr = {self.threshold} N, "
                         f"effective PLR <= {self.target_plr:g}")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)

        return [save_figure(out / "network_capacity.png", draw, size=(7, 4.5))]

    def section(self, ctx: ReportContext) -> str:
        rows = [[n, *[f"{a:.1f} ± {c:.1f}" for a, c in zip(r.admitted, r.ci95)],
                 ", ".join("-" if math.isinf(x) else f"{x:.1f}"
                           for x in r.min_snr_per_copies_db), f"{100 * r.served:.0f} %"]
                for n, r in self.models.items()]
        head = ["model", *[f"{w:g} MHz" for w in self.bandwidths_mhz],
                "min SNR with 1..L copies (dB)", "users served"]
        return section(self.title, table(head, rows), para(self.summary()))

    def summary(self) -> str:
        s = (f"Model '{self.resource_model}': {self.drops} drops of {self.users} users uniform "
             f"in a UMa disc of radius {self.radius_m:g} m; each user takes the fewest "
             f"diversity copies whose minimum SNR its mean SNR meets, each copy of a "
             f"{self.packet_bits}-bit packet costs {self.res_per_copy} resource elements per "
             f"1 ms, and the band B x 1 ms admits the most users whose copies fit. Paper: "
             f"{paper.CAPACITY['baseline_30db_users']} users without restoration, "
             f"+{100 * paper.CAPACITY['xhap_gain']:.1f} % with xHAP, under a resource model it "
             f"does not state.")
        base = self.models.get(BASELINE)
        if base is None or not self.bandwidths_mhz:
            return s
        w = self.bandwidths_mhz[-1]
        s += f" Ours at {w:g} MHz: baseline {base.admitted[-1]:.1f}"
        for n, r in self.models.items():
            if n == BASELINE:
                continue
            rel = (f" ({100 * (r.admitted[-1] / base.admitted[-1] - 1):+.1f} %)"
                   if base.admitted[-1] else "")
            s += f", {n} {r.admitted[-1]:.1f}{rel}"
        s += "."
        most = compare.leaders({n: r.admitted[-1] for n, r in self.models.items()},
                               lower_is_better=False)
        s += (f" Most users at {w:g} MHz: <b>{compare.names_phrase(most)}</b>"
              f"{' (a tie)' if len(most) > 1 else ''}.")
        return s


EXPERIMENT = Experiment("capacity", "capacity", "network capacity", run)
