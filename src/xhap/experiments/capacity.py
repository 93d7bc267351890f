"""Network capacity: admitted users versus bandwidth (fig. network_capacity).

The paper leaves the resource model open. Default (``capacity_model = "resource-elements"``):
every 1 ms each user sends one N_b-bit packet, which takes ceil(N_b / eta) resource elements
(REs) per diversity copy (eta = b(M) R); the band holds B x 1 ms REs, so with N users each gets
``c(N) = min(L_div, floor(B * 1 ms / (N ceil(N_b / eta))))`` copies. N users are admitted when
c(N) >= 1 and every one of them (independent shadowing and fading at the given mean SNR, c(N)
diversity branches) meets the effective PLR target. The capacity is the largest such N.
Resource models are looked up in ``RESOURCE_MODELS``; add one there to swap it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..link.channel import draw_channel
from ..link.simulate import lost_indices
from ..plotting import save_figure
from ..report import compare, paper
from ..report.figures import color
from ..report.html import para, section, table
from .base import BASELINE, Experiment, ReportContext, Table
from .runtime import Executor, Runtime


def re_copies(n_users: int, bandwidth_hz: float, link) -> int:
    per_copy = math.ceil(link.packet_bits / link.spectral_efficiency)
    res = bandwidth_hz * 1e-3
    return min(link.l_div, int(res // (n_users * per_copy)))


RESOURCE_MODELS = {"resource-elements": re_copies}


def point(rt: Runtime, name: str, snr_db: float, copies: int, users: tuple) -> list[float]:
    """Effective PLR of each user in ``users`` (seeded by user index) with ``copies`` branches."""
    cfg, E = rt.cfg, rt.cfg.experiments
    out = []
    for u in users:
        draws = draw_channel(cfg.link, E.capacity_steps, cfg.seed, stream=f"user{u}",
                             l_div=copies)
        lost = lost_indices(draws, snr_db, cfg.link)
        if name == BASELINE or lost.size == 0:
            out.append(lost.size / E.capacity_steps)
            continue
        if lost.size > E.max_raw_plr * E.capacity_steps:
            out.append(lost.size / E.capacity_steps)
            continue
        k, r = rt.restorer(name).count(lost, [E.capacity_threshold], "paper")
        out.append((k - int(r[0])) / E.capacity_steps)
    return out


def run(rt: Runtime, executor: Executor | None = None, done=None,
        chunk: int = 16) -> CapacityResult:
    cfg, E = rt.cfg, rt.cfg.experiments
    ex = executor or Executor(1)
    copies_of = RESOURCE_MODELS[E.capacity_model]
    link = cfg.link
    per_copy = math.ceil(link.packet_bits / link.spectral_efficiency)
    bws = [b * 1e6 for b in E.capacity_bandwidths_mhz]
    runs = [(BASELINE, E.capacity_snr_baseline_db)] + [(n, E.capacity_snr_restored_db)
                                                       for n in rt.names]
    tasks, keys = [], []
    for name, snr in runs:
        for c in range(1, link.l_div + 1):
            n_max = int(max(bws) * 1e-3 // (per_copy * c))
            for a in range(0, n_max, chunk):
                tasks.append((name, snr, c, tuple(range(a, min(n_max, a + chunk)))))
                keys.append((name, c))
    vals = ex.map(point, rt.spec, tasks)
    pools: dict = {}
    for k, v in zip(keys, vals):
        pools.setdefault(k, []).extend(v)
    target = cfg.search.target_plr
    models = {}
    for name, snr in runs:
        admitted = []
        for B in bws:
            best = 0
            for n in range(1, int(B * 1e-3 // per_copy) + 1):
                c = copies_of(n, B, link)
                if c < 1:
                    break
                plrs = np.asarray(pools.get((name, c), []))[:n]
                if plrs.size == n and (plrs <= target).all():
                    best = n
            admitted.append(best)
        models[name] = Row(float(snr), tuple(admitted))
    return CapacityResult(tuple(E.capacity_bandwidths_mhz), E.capacity_threshold,
                          E.capacity_model, per_copy, E.capacity_steps, target, link.packet_bits,
                          models)


@dataclass(frozen=True)
class Row:
    snr_db: float
    admitted: tuple[int, ...]          # per bandwidth


@dataclass(frozen=True)
class CapacityResult:
    key: ClassVar[str] = "capacity"
    title: ClassVar[str] = "Network capacity (fig. network_capacity)"
    bandwidths_mhz: tuple[float, ...] = ()
    threshold: float = 0.1
    resource_model: str = ""
    res_per_copy: int = 0
    steps_per_user: int = 0
    target_plr: float = 1e-5
    packet_bits: int = 256
    models: dict = field(default_factory=dict)     # name -> Row

    def to_json(self) -> dict:
        return {"bandwidths_mhz": list(self.bandwidths_mhz), "threshold": self.threshold,
                "resource_model": self.resource_model, "res_per_copy": self.res_per_copy,
                "steps_per_user": self.steps_per_user, "target_plr": self.target_plr,
                "models": {n: {"snr_db": r.snr_db, "admitted": list(r.admitted)}
                           for n, r in self.models.items()}}

    def table(self) -> Table:
        return Table("capacity", ("model", "snr_db",
                                  *[f"users_{w:g}MHz" for w in self.bandwidths_mhz]),
                     tuple((n, r.snr_db, *r.admitted) for n, r in self.models.items()))

    def figures(self, out: Path) -> list[Path]:
        def draw(ax):
            for name, r in self.models.items():
                ax.plot(self.bandwidths_mhz, r.admitted, marker="o", color=color(name),
                        ls="--" if name == BASELINE else "-", label=f"{name} @ {r.snr_db:g} dB")
            ax.set_xlabel("bandwidth (MHz)")
            ax.set_ylabel("admitted haptic users")
            ax.set_title(f"T_thr = {self.threshold} N, effective PLR <= {self.target_plr:g}")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)

        return [save_figure(out / "network_capacity.png", draw, size=(7, 4.5))]

    def section(self, ctx: ReportContext) -> str:
        rows = [[n, f"{r.snr_db:g}", *r.admitted] for n, r in self.models.items()]
        return section(self.title, table(["model", "SNR (dB)",
                                          *[f"{w:g} MHz" for w in self.bandwidths_mhz]], rows),
                       para(self.summary()))

    def summary(self) -> str:
        s = (f"Resource model '{self.resource_model}': each {self.packet_bits}-bit packet takes "
             f"{self.res_per_copy} resource elements per diversity copy, the band B x 1 ms; "
             f"{self.steps_per_user:,} steps per user. Paper: "
             f"{paper.CAPACITY['baseline_30db_users']} users at 30 dB without restoration, "
             f"+{100 * paper.CAPACITY['xhap_gain']:.1f} % with xHAP at 20 dB, under a resource "
             f"model it does not state.")
        base = self.models.get(BASELINE)
        if base is not None and base.admitted:
            w = self.bandwidths_mhz[-1]
            s += f" Ours at {w:g} MHz: baseline {base.admitted[-1]}"
            for n, r in self.models.items():
                if n == BASELINE:
                    continue
                rel = (f" ({100 * (r.admitted[-1] / base.admitted[-1] - 1):+.1f} %)"
                       if base.admitted[-1] else "")
                s += f", {n} {r.admitted[-1]}{rel}"
            s += "."
            most = compare.leaders({n: r.admitted[-1] for n, r in self.models.items()},
                                   lower_is_better=False)
            s += (f" Most users at {w:g} MHz: <b>{compare.names_phrase(most)}</b>"
                  f"{' (a tie)' if len(most) > 1 else ''}.")
        none = [n for n, r in self.models.items() if not any(r.admitted)]
        if none:
            s += (f" {compare.names_phrase(none)} admit{'s' if len(none) == 1 else ''} no user "
                  f"at any bandwidth: a user is admitted only "
                  f"if it meets {self.target_plr:g} on its own channel at this experiment's "
                  f"SNR (compare their minimum SNR above).")
        return s


EXPERIMENT = Experiment("capacity", "capacity", "network capacity", run)
