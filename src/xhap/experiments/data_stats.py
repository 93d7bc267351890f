"""The data section of the report: which dataset and world, and the statistics that tell a
rendered world from a sensed one (contact share, one-step force change, what a zero-order hold
restores at one step, force at rest in free space, peak force) per activity of the reported
split."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from ..activities import ACTIVITY_LABELS
from ..features import regime, regime_by_activity
from ..report import compare, paper
from ..report.html import esc, para, section, table
from .base import Experiment, ReportContext, Table
from .runtime import Runtime

COLUMNS = ("contact_share", "zero_share", "rate_mean", "jerk_mean", "rate_contact",
           "jerk_contact", "rate_p50", "rate_p99", "df_share_above_005", "df_share_above_01",
           "zoh_restored_005", "free_force_p50_n", "peak_force_n")


def run(rt: Runtime, executor=None, done=None) -> DataResult:
    ds = rt.dataset
    test = rt.split.test
    d = rt.cfg.data
    return DataResult(ds.name, "" if ds.root is not None else d.world,
                      d.device + (f", {d.profile}" if d.world == "virtual" else ""),
                      regime_by_activity(test), regime(test))


@dataclass(frozen=True)
class DataResult:
    key: ClassVar[str] = "data"
    title: ClassVar[str] = "Data: the reported sessions and their regime"
    dataset: str = ""
    world: str = ""                      # built-in world ("" for a user dataset)
    device: str = ""
    by_activity: dict = field(default_factory=dict)
    overall: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {"dataset": self.dataset, "world": self.world, "device": self.device,
                "by_activity": self.by_activity, "overall": self.overall}

    def table(self) -> Table:
        rows = [(a, *(m[k] for k in COLUMNS)) for a, m in self.by_activity.items()]
        rows.append(("overall", *(self.overall[k] for k in COLUMNS)))
        return Table("data", ("activity", *COLUMNS), tuple(rows))

    def figures(self, out: Path) -> list[Path]:
        return []

    def section(self, ctx: ReportContext) -> str:
        rows = []
        for a, m in [*self.by_activity.items(), ("overall", self.overall)]:
            rows.append([ACTIVITY_LABELS.get(a, a), f"{100 * m['contact_share']:.1f}",
                         f"{100 * m.get('zero_share', 0.0):.1f}",
                         f"{m.get('rate_mean', 0.0):.4f}", f"{m.get('jerk_mean', 0.0):.4f}",
                         f"{m.get('rate_contact', 0.0):.4f}", f"{m.get('jerk_contact', 0.0):.4f}",
                         f"{m.get('rate_p50', 0.0):.4f} / {m.get('rate_p99', 0.0):.4f}",
                         f"{100 * m['df_share_above_005']:.2f}",
                         f"{100 * m['zoh_restored_005']:.2f}", f"{m['free_force_p50_n']:.4f}",
                         f"{m['peak_force_n']:.2f}"])
        pe = paper.EASY_HARD
        rows.append(["paper (Sec. IV-C, xHAP's easy / hard regions)", "-", "-",
                     f"~{pe['easy']['force_rate']} / ~{pe['hard']['force_rate']}",
                     f"&lt; {pe['easy']['force_jerk_below']} / "
                     f"&lt; {pe['hard']['force_jerk_below']}",
                     "-", "-", "-", "-", "-", "-", "≤ 3.3 (Omni)"])
        return section(self.title, table(
            ["activity", "contact (%)", "exactly 0 N (%)", "rate (N/step)", "jerk (N/step^2)",
             "rate in contact", "jerk in contact", "rate p50 / p99", "|dF| > 0.05 N (%)",
             "zero-order hold restores at 0.05 N (%)", "|F| at rest in free space (N)",
             "peak |F| (N)"], rows),
            para("Rate and jerk: the mean over the axes of |F[t] - F[t-1]| and "
                 "|F[t] - 2 F[t-1] + F[t-2]|, as the paper's Sec. IV-C and the easy/hard "
                 "table of the model section; the paper states them for its models' easy and "
                 "hard regions only."), para(self.summary()))

    def summary(self) -> str:
        if not self.by_activity:
            return ""
        what = (f"the built-in <b>{esc(self.world)}</b> world" + (
            f" ({esc(self.device)} profile)" if self.world == "virtual" else "")
            if self.world else f"the dataset <b>{esc(self.dataset)}</b>")
        zoh = {a: m["zoh_restored_005"] for a, m in self.by_activity.items()}
        hard = compare.best(zoh)
        s = (f"Reported on {what}. Repeating the last sample (a zero-order hold) already restores "
             f"{100 * self.overall['zoh_restored_005']:.2f} % of isolated losses at 0.05 N; the "
             f"hardest activity for it is {ACTIVITY_LABELS.get(hard, hard)} "
             f"({100 * zoh[hard]:.2f} %). ")
        free = self.overall["free_force_p50_n"]
        s += ("Out of contact the force is exactly zero: it is rendered from the device position, "
              "not measured." if free == 0.0 else
              f"Out of contact the force sits at {free:.4f} N (median): a sensor's noise and "
              f"offset.")
        return s


EXPERIMENT = Experiment("data", "data", "data statistics of the reported sessions", run)
