"""Network capacity: admitted haptic users versus cell radius and bandwidth in a UMa cell
(figs. network_capacity, capacity_radius).

The paper leaves the resource model open; ours (``capacity_model = "uma-drops"``, docs):

1. **Requirements, once per receiver.** s_c, the minimum mean SNR at which the effective PLR
   meets ``search.target_plr`` with c = 1 .. L_div diversity copies (the min-SNR search of
   :mod:`xhap.link.search`, restoration at ``restoration.capacity``, averaged over the seeds);
   infinite where c copies do not reach the target below ``search.hi_db``; s_{L_div} is the
   min-SNR experiment's, reused. They serve every radius, bandwidth and drop.
2. **Drops.** ``capacity_drops`` times, ``capacity_users`` users uniform over the area of a disc
   (``coverage.d_min_m`` .. R) around the base station, for every R of ``capacity_radii_m``,
   each LOS with the TR 38.901 UMa probability and with its own log-normal shadowing; mean SNR
   from the link budget of :mod:`xhap.coverage` (``Ptx + G - PL(d) - X - N``). The radii share
   their draws (common random numbers, :func:`~xhap.experiments.capacity_model.drop_snrs`).
3. **Admission.** Each user takes the fewest copies c with SNR_u >= s_c (none: outage, not
   admitted). A copy of an N_b-bit packet costs ceil(N_b / eta) resource elements per 1 ms
   (eta = b(M) R); a band B holds B x 1 ms of them. Admitted = the most users whose copies fit,
   i.e. the cheapest first.
4. **The ceiling.** No receiver can admit more than min(users, floor(B x 1 ms / per copy)):
   a drop that reaches it is set by the band (every admitted user on one copy) or by the
   number of users, not by the receiver. A (radius, bandwidth) point is *at the ceiling* for
   a receiver when any of its drops reaches it; the headline is taken at the channel bandwidth
   (``coverage.bandwidth_hz``) and the smallest radius where no receiver is at the ceiling
   (none: no gain is given).
5. Mean over drops with a 95 % Student-t interval, per receiver, radius and bandwidth.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..errors import XhapError
from ..plotting import save_figure
from ..report import compare, paper
from ..report.figures import color
from ..report.html import para, section, table
from . import capacity_model as cm
from .base import BASELINE, Experiment, ReportContext, Table
from .min_snr import search_one
from .runtime import Executor, Runtime


def requirement(rt: Runtime, name: str, copies: int, seed_index: int) -> float:
    """Minimum mean SNR (dB) of ``name`` (or the baseline) with ``copies`` diversity copies,
    one seed; ``inf`` where the target is not reached below ``search.hi_db``."""
    link = dataclasses.replace(rt.cfg.link, l_div=copies)
    try:
        return search_one(rt, name, link, rt.cfg.restoration.capacity, "paper",
                          seed_index)
    except XhapError:                       # not reached even at search.hi_db
        return math.inf


def run(rt: Runtime, executor: Executor | None = None, done=None) -> CapacityResult:
    cfg, E, R = rt.cfg, rt.cfg.experiments, rt.cfg.restoration
    ex = executor or Executor(1)
    link = cfg.link
    per_copy = cm.res_per_copy(link)
    radii = tuple(sorted({float(r) for r in E.capacity_radii_m}))
    if not radii:
        raise XhapError("experiments.capacity_radii_m is empty")
    bws, head_bw = cm.headline_bandwidths(cfg)
    names = [BASELINE, *rt.names]
    known = cm.from_min_snr(rt, done, names)
    tasks = [(n, c, s) for n in names for c in range(1, link.l_div + 1)
             for s in range(E.seeds) if (n, c, s) not in known]
    vals = dict(zip(tasks, ex.map(requirement, rt.spec, tasks)))
    per: dict = {}
    for n in names:
        for c in range(1, link.l_div + 1):
            per[(n, c)] = [known[(n, c, s)] if (n, c, s) in known else vals[(n, c, s)]
                           for s in range(E.seeds)]
    snrs = []                                    # [drop][radius]: common random numbers
    for k in range(E.capacity_drops):
        draws = cm.drop_draws(cfg, k)
        snrs.append([cm.drop_snrs(cfg, k, r, draws) for r in radii])
    models = {}
    for n in names:
        req = tuple(float(np.mean(per[(n, c)])) for c in range(1, link.l_div + 1))
        counts, top = cm.sweep(snrs, req, [b * 1e6 for b in bws], per_copy)
        served = tuple(float(np.mean([(cm.copies_needed(s[i], req) > 0).mean() for s in snrs]))
                       for i in range(len(radii)))
        models[n] = Row(req,
                        tuple(tuple(float(x) for x in row) for row in counts.mean(axis=0)),
                        tuple(tuple(cm.interval95(counts[:, i, j].astype(np.float64))
                                    for j in range(len(bws))) for i in range(len(radii))),
                        tuple(tuple(int(x) for x in row) for row in top.sum(axis=0)),
                        served)
    j = bws.index(head_bw)
    head_r = cm.headline_radius(radii, {n: [r.at_ceiling(i, j) for i in range(len(radii))]
                                        for n, r in models.items()})
    return CapacityResult(bws, radii, R.capacity, E.capacity_model, per_copy,
                          E.steps, cfg.search.target_plr, link.packet_bits, E.capacity_users,
                          E.capacity_drops, head_bw, head_r, models)


@dataclass(frozen=True)
class Row:
    min_snr_per_copies_db: tuple[float, ...]         # s_c for c = 1 .. L_div
    admitted: tuple[tuple[float, ...], ...]          # [radius][bandwidth] mean over drops
    ci95: tuple[tuple[float, ...], ...]              # half-width of the 95 % interval
    ceiling_drops: tuple[tuple[int, ...], ...]       # drops that reach the ceiling
    served: tuple[float, ...]                        # [radius] share some copy count covers

    def at_ceiling(self, i: int, j: int) -> bool:
        return self.ceiling_drops[i][j] > 0


@dataclass(frozen=True)
class CapacityResult:
    key: ClassVar[str] = "capacity"
    title: ClassVar[str] = "Network capacity (figs. network_capacity, capacity_radius)"
    bandwidths_mhz: tuple[float, ...] = ()
    radii_m: tuple[float, ...] = ()
    threshold: float = 0.1
    resource_model: str = ""
    res_per_copy: int = 0
    steps: int = 0
    target_plr: float = 1e-5
    packet_bits: int = 256
    users: int = 0
    drops: int = 0
    headline_bandwidth_mhz: float = 20.0
    headline_radius_m: float | None = None     # None: some receiver at the ceiling everywhere
    models: dict = field(default_factory=dict)     # name -> Row

    @property
    def ceiling_users(self) -> tuple[int, ...]:
        """Per bandwidth: the most users any receiver can admit in one drop."""
        return tuple(cm.ceiling(self.users, b * 1e6, self.res_per_copy)
                     for b in self.bandwidths_mhz)

    @property
    def jh(self) -> int:
        """Index of the headline bandwidth."""
        return self.bandwidths_mhz.index(self.headline_bandwidth_mhz)

    @property
    def ih(self) -> int | None:
        """Index of the headline radius (None: no radius qualifies)."""
        r = self.headline_radius_m
        return None if r is None else self.radii_m.index(r)

    def flagged(self, i: int, j: int) -> list[str]:
        """The receivers at the ceiling at radius ``i``, bandwidth ``j``."""
        return [n for n, r in self.models.items() if r.at_ceiling(i, j)]

    def headline(self) -> dict:
        """The headline point: admitted users, interval and gain over the baseline there."""
        i, j = self.ih, self.jh
        out = {"bandwidth_mhz": self.headline_bandwidth_mhz, "radius_m": self.headline_radius_m,
               "ceiling_users": self.ceiling_users[j],
               "at_ceiling_radii_m": [r for k, r in enumerate(self.radii_m)
                                      if self.flagged(k, j)],
               "admitted": {}, "ci95": {}, "gain": {}}
        if i is None:
            return out
        base = self.models.get(BASELINE)
        b = base.admitted[i][j] if base else 0.0
        for n, r in self.models.items():
            out["admitted"][n] = r.admitted[i][j]
            out["ci95"][n] = r.ci95[i][j]
            if n != BASELINE:
                out["gain"][n] = r.admitted[i][j] / b - 1 if b > 0 else None
        return out

    def to_json(self) -> dict:
        def num(x):
            return None if math.isinf(x) else x

        return {"bandwidths_mhz": list(self.bandwidths_mhz), "radii_m": list(self.radii_m),
                "threshold": self.threshold, "resource_model": self.resource_model,
                "res_per_copy": self.res_per_copy, "steps": self.steps,
                "target_plr": self.target_plr, "users_per_drop": self.users,
                "drops": self.drops, "ceiling_users": list(self.ceiling_users),
                "headline": self.headline(),
                "models": {n: {"min_snr_per_copies_db": [num(x) for x in
                                                         r.min_snr_per_copies_db],
                               "admitted": [list(a) for a in r.admitted],
                               "ci95": [list(c) for c in r.ci95],
                               "ceiling_drops": [list(c) for c in r.ceiling_drops],
                               "at_ceiling": [[c > 0 for c in row] for row in r.ceiling_drops],
                               "served": list(r.served)}
                           for n, r in self.models.items()}}

    def table(self) -> Table:
        cap = self.ceiling_users
        return Table("capacity", ("model", "radius_m", "bandwidth_mhz", "admitted", "ci95",
                                  "ceiling_users", "drops_at_ceiling", "at_ceiling", "served"),
                     tuple((n, R, w, r.admitted[i][j], r.ci95[i][j], cap[j],
                            r.ceiling_drops[i][j], r.at_ceiling(i, j), r.served[i])
                           for n, r in self.models.items()
                           for i, R in enumerate(self.radii_m)
                           for j, w in enumerate(self.bandwidths_mhz)))

    def figures(self, out: Path) -> list[Path]:
        if not self.models or not self.radii_m:
            return []
        i = self.ih if self.ih is not None else len(self.radii_m) - 1
        j = self.jh
        where = (f"the headline radius {self.radii_m[i]:g} m" if self.ih is not None else
                 f"r = {self.radii_m[i]:g} m (every radius has a receiver at the ceiling)")
        base = paper.CAPACITY["baseline_30db_users"]
        ref = [base, base * (1 + paper.CAPACITY["xhap_gain"])]

        def by_band(ax):
            for name, r in self.models.items():
                ax.errorbar(self.bandwidths_mhz, r.admitted[i], yerr=r.ci95[i], marker="o",
                            capsize=3, color=color(name),
                            ls="--" if name == BASELINE else "-", label=name)
            ax.plot(self.bandwidths_mhz, self.ceiling_users, color="0.5", lw=2, alpha=0.5,
                    label="ceiling min(users, B x 1 ms / per copy)")
            w = self.headline_bandwidth_mhz
            ax.scatter([w, w], ref, marker="x", color="k", zorder=5,
                       label="paper (baseline, xHAP)")
            ax.set_xlabel("bandwidth (MHz)")
            ax.set_ylabel("admitted haptic users (mean over drops, 95 % CI)")
            ax.set_title(f"UMa cell at {where}, T_thr = {self.threshold} N, "
                         f"effective PLR <= {self.target_plr:g}", fontsize=9)
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)

        def by_radius(ax):
            for name, r in self.models.items():
                y = [a[j] for a in r.admitted]
                ax.errorbar(self.radii_m, y, yerr=[c[j] for c in r.ci95], marker="o",
                            capsize=3, color=color(name),
                            ls="--" if name == BASELINE else "-", label=name)
                top = [k for k in range(len(self.radii_m)) if r.at_ceiling(k, j)]
                if top:
                    ax.scatter([self.radii_m[k] for k in top], [y[k] for k in top], s=90,
                               facecolors="none", edgecolors=color(name), zorder=4)
            ax.axhline(self.ceiling_users[j], color="0.4", lw=1.2, ls="-.",
                       label=f"ceiling at {self.headline_bandwidth_mhz:g} MHz "
                             f"({self.ceiling_users[j]} users; circled: reached)")
            if self.ih is not None:
                ax.axvline(self.headline_radius_m, color="k", lw=0.8, ls=":",
                           label=f"headline radius {self.headline_radius_m:g} m")
                ax.scatter([self.headline_radius_m] * 2, ref, marker="x", color="k",
                           zorder=5, label="paper (baseline, xHAP)")
            ax.set_xlabel("cell radius (m)")
            ax.set_ylabel("admitted haptic users (mean over drops, 95 % CI)")
            ax.set_title(f"UMa cell, {self.headline_bandwidth_mhz:g} MHz, "
                         f"T_thr = {self.threshold} N, effective PLR <= {self.target_plr:g}",
                         fontsize=9)
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)

        return [save_figure(out / "network_capacity.png", by_band, size=(7, 4.5)),
                save_figure(out / "capacity_radius.png", by_radius, size=(7, 4.5))]

    def section(self, ctx: ReportContext) -> str:
        if not self.models or not self.radii_m:
            return section(self.title, para(self.summary()))
        j, n_d = self.jh, self.drops

        def cell(r, i, k):
            c = r.ceiling_drops[i][k]
            return (f"{r.admitted[i][k]:.1f} ± {r.ci95[i][k]:.1f}"
                    + (f" [ceiling {c}/{n_d}]" if c else ""))

        rad = [[n, *[cell(r, i, j) for i in range(len(self.radii_m))],
                ", ".join("-" if math.isinf(x) else f"{x:.2f}"
                          for x in r.min_snr_per_copies_db)]
               for n, r in self.models.items()]
        rad_head = ["model", *[f"r = {R:g} m" for R in self.radii_m],
                    "min SNR with 1..L copies (dB)"]
        served = [[n, *[f"{100 * s:.0f} %" for s in r.served]] for n, r in self.models.items()]
        i = self.ih if self.ih is not None else len(self.radii_m) - 1
        band = [[n, *[cell(r, i, k) for k in range(len(self.bandwidths_mhz))]]
                for n, r in self.models.items()]
        band_head = ["model", *[f"{w:g} MHz" for w in self.bandwidths_mhz]]
        return section(
            self.title,
            para(f"Admitted users at {self.headline_bandwidth_mhz:g} MHz by cell radius "
                 f"(ceiling {self.ceiling_users[j]} users; [ceiling k/{n_d}]: k drops reach "
                 "it):"), table(rad_head, rad),
            para("Users some copy count serves, by cell radius:"), table(rad_head[:-1], served),
            para(f"Admitted users by bandwidth at r = {self.radii_m[i]:g} m (ceilings "
                 f"{', '.join(str(c) for c in self.ceiling_users)} users):"),
            table(band_head, band), para(self.summary()))

    def _who(self, names: list[str]) -> str:
        """'every receiver', 'every restoring receiver' or the names."""
        restoring = [n for n in self.models if n != BASELINE]
        if set(names) == set(self.models):
            return "every receiver"
        if restoring and set(names) == set(restoring):
            return "every restoring receiver"
        return compare.names_phrase(names)

    def summary(self) -> str:
        s = (f"Model '{self.resource_model}': {self.drops} drops of {self.users} users uniform "
             f"in a UMa disc of radius {', '.join(f'{r:g}' for r in self.radii_m)} m (the same "
             f"draws at every radius); each user takes the fewest diversity copies whose "
             f"minimum SNR its mean SNR meets, each copy of a {self.packet_bits}-bit packet "
             f"costs {self.res_per_copy} resource elements per 1 ms, and the band B x 1 ms "
             f"admits the most users whose copies fit. Paper: "
             f"{paper.CAPACITY['baseline_30db_users']} users without restoration, "
             f"+{100 * paper.CAPACITY['xhap_gain']:.1f} % with xHAP, under a resource model it "
             f"does not state.")
        if not self.models or not self.radii_m or not self.bandwidths_mhz:
            return s
        j, w = self.jh, self.headline_bandwidth_mhz
        K = self.ceiling_users[j]
        one = int(cm.band_res(w * 1e6) // self.res_per_copy)
        s += (f" At {w:g} MHz no receiver can admit more than {K} users of a drop (the "
              f"fewer of its {self.users} users and the band's {one} one-copy users, "
              f"{cm.band_res(w * 1e6):,.0f} / {self.res_per_copy} resource elements); a receiver "
              f"that reaches it in a drop is set by the band, not by its restoration.")
        hits = [(R, self.flagged(i, j)) for i, R in enumerate(self.radii_m)]
        hits = [(R, f) for R, f in hits if f]
        if hits:
            s += " The ceiling binds at " + "; ".join(
                f"{R:g} m for {self._who(f)}" for R, f in hits) + "."
        if self.ih is None:
            return s + (f" At every radius of the sweep (up to {self.radii_m[-1]:g} m) some "
                        f"receiver reaches the ceiling at {w:g} MHz, so this experiment does "
                        f"not separate the receivers and no capacity gain is given (widen "
                        f"experiments.capacity_radii_m).")
        i, R = self.ih, self.headline_radius_m
        h = self.headline()
        base = self.models.get(BASELINE)
        s += (f" Headline at {w:g} MHz and r = {R:g} m, the smallest radius of the sweep where "
              f"no receiver reaches the ceiling:")
        pb = paper.CAPACITY["baseline_30db_users"]
        pg = 100 * paper.CAPACITY["xhap_gain"]
        first = True
        if base is not None:
            a = base.admitted[i][j]
            s += (f" baseline {a:.1f} ± {base.ci95[i][j]:.1f} users (paper {pb}; "
                  f"{compare.signed(a - pb, ' users', '{:.1f}')})")
            first = False
        for n, r in self.models.items():
            if n == BASELINE:
                continue
            g = h["gain"].get(n)
            rel = "" if g is None else f" ({compare.signed(100 * g, ' %', '{:.1f}')})"
            s += f"{'' if first else ','} {n} {r.admitted[i][j]:.1f} ± {r.ci95[i][j]:.1f}{rel}"
            first = False
        s += "."
        gx = h["gain"].get("xhap")
        if gx is not None:
            s += (f" xHAP's gain over the baseline: {compare.signed(100 * gx, ' %', '{:.1f}')} "
                  f"vs paper +{pg:.1f} % ({compare.signed(100 * gx - pg, ' points', '{:.1f}')}).")
        pxu = pb * (1 + paper.CAPACITY["xhap_gain"])
        if pxu > K:
            s += (f" The paper's xHAP count ({pxu:.0f} users) is above this band's ceiling "
                  f"({K}), so its resource model packs more users into {w:g} MHz than ours.")
        vals = {n: r.admitted[i][j] for n, r in self.models.items()}
        most = compare.leaders(vals, lower_is_better=False)
        s += (f" Most users there: <b>{compare.names_phrase(most)}</b>"
              f"{' (a tie)' if len(most) > 1 else ''}.")
        s += self._classes(i, j)
        if base is not None:
            s += (f" The baseline serves {100 * base.served[0]:.0f} % of the users at "
                  f"{self.radii_m[0]:g} m and {100 * base.served[-1]:.0f} % at "
                  f"{self.radii_m[-1]:g} m (outage: no copy count meets its requirement).")
        return s

    def _classes(self, i: int, j: int) -> str:
        """The baseline, the best classical and the best learned receiver at the headline
        point, and whether their 95 % intervals separate them."""
        from ..estimators import REGISTRY

        groups = {"the baseline": [BASELINE] if BASELINE in self.models else [],
                  "best classical": [n for n in self.models if n in REGISTRY
                                     and REGISTRY[n].kind != "learned"],
                  "best learned": [n for n in self.models if n in REGISTRY
                                   and REGISTRY[n].kind == "learned"]}
        pick = {}
        for label, ns in groups.items():
            if ns:
                pick[label] = compare.leaders({n: self.models[n].admitted[i][j] for n in ns},
                                              lower_is_better=False)
        if len(pick) < 2:
            return ""
        parts = []
        items = list(pick.items())
        for (la, a), (lb, b) in zip(items, items[1:]):
            ra, rb = self.models[a[0]], self.models[b[0]]
            d = rb.admitted[i][j] - ra.admitted[i][j]
            apart = abs(d) > ra.ci95[i][j] + rb.ci95[i][j]
            what = "the same users as" if d == 0 else \
                f"{compare.more_or_less(d, ' users', fmt='{:.1f}')} than"
            parts.append(f"{lb} ({compare.names_phrase(b)}) {what} "
                         f"{la}{'' if la == 'the baseline' else f' ({compare.names_phrase(a)})'}"
                         f" (95 % intervals {'apart' if apart else 'overlapping'})")
        text = "; ".join(parts)
        return " " + text[0].upper() + text[1:] + "."


EXPERIMENT = Experiment("capacity", "capacity", "network capacity", run, needs_snr=True)
