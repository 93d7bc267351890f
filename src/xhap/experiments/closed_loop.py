"""The receivers inside the teleoperation loop (``closed-loop``; docs/loop.md, "The experiment").

Every receiver runs in the loop of the built-in world (:mod:`xhap.loop`): sessions of
``loop.duration_s`` of each activity of ``loop.activities``, ``loop.seeds`` root seeds (seed + s:
the session and the loss draws), under each controller of ``loop.passivities``, at

* the operating points: the lowest open-loop minimum SNR of the receivers (the ``min_snr``
  experiment, at the headline threshold, paper mode, the first MCS of
  ``experiments.min_snr_mcs``) minus each of ``loop.snr_below_db``, and the hold's own minimum
  SNR, each at the middle delay of ``loop.delays_ms``;
* the delays of ``loop.delays_ms``, at the middle operating point.

Each run is compared with the same session's loop over a perfect link (same delay, control and
seed). The open-loop rankings (Table II's MSE, the minimum SNR) are set beside the closed-loop
one (transparency RMS at the middle operating point, no control) by Kendall's tau.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..activities import ACTIVITIES
from ..errors import ConfigError, XhapError
from ..link.loss import loss_model
from ..loop import PASSIVITY, compare, run_loop
from ..plotting import save_figure
from ..report.figures import color
from ..report.html import para, section, table
from .base import Experiment, ReportContext, Table
from .runtime import Executor, Runtime

FIELDS = ("generated_j", "generated_beyond_j", "generated_share", "rms_n", "contact_rms_n",
          "jnd_inside", "outage_ms_p99", "jnd_inside_lossless", "contact_losses",
          "oscillation_beyond", "task", "lost_backward", "lost_forward", "min_energy_j")
_REFS: dict = {}                  # per worker: the lossless loops already run


def _task_score(t: dict) -> float:
    """One number per task outcome: 1 for the lossless loop's own, falling with the deviation
    from it (1 - |1 - ratio|, at least 0; a ratio of 0.5 and one of 1.5 both score 0.5), NaN
    where the lossless loop has nothing to compare with (no hold, a box that stayed, no
    strike, no contact)."""
    k = t["kind"]
    if k == "hold":
        return float("nan") if t["within_10pct"] is None else t["within_10pct"]
    if k == "push":
        r = t["ratio"]
    elif k == "taps":
        r = t["strikes"] / t["lossless"] if t["lossless"] else None
    else:
        r = t["contact_s"] / t["lossless_s"] if t["lossless_s"] else None
    return float("nan") if r is None else max(0.0, 1.0 - abs(1.0 - r))


def _num(x) -> float:
    return float("nan") if x is None else float(x)


def _cfg(rt: Runtime, seed_index: int):
    c = rt.cfg
    return c.replace(**{"seed": c.seed + seed_index, "data.duration_s": c.loop.duration_s})


def point(rt: Runtime, name: str, activity: str, seed_index: int, snr_db: float,
          delay_ms: float, passivity: str) -> dict:
    """One receiver's run in the loop and its figures beside the lossless loop's."""
    cfg = _cfg(rt, seed_index)
    rep = (cfg.data.test_repetitions or (0,))[0]
    key = (rt.spec, activity, seed_index, delay_ms, passivity)
    if key not in _REFS:
        if len(_REFS) >= 16:                     # a few sessions' arrays, not the grid's
            _REFS.pop(next(iter(_REFS)))
        ref = run_loop(cfg, activity, rep, None, 20, delay_ms=delay_ms, lossless=True,
                       passivity=passivity, codec="none")
        _REFS[key] = dataclasses.replace(ref, channel=None)
    run = run_loop(cfg, activity, rep, rt.estimator(name), rt.window(name),
                   loss_model(cfg.link), snr_db, delay_ms=delay_ms, passivity=passivity,
                   codec="none")
    m = compare(run, _REFS[key], cfg.codec.k_jnd, cfg.codec.a_n)
    return {"generated_j": m["energy"]["generated_j"],
            "generated_beyond_j": m["energy"]["generated_j"]
            - m["lossless"]["energy"]["generated_j"],
            "generated_share": m["energy"]["generated_share"],
            "rms_n": m["transparency"]["rms_n"],
            "contact_rms_n": m["transparency"]["contact_rms_n"],
            "jnd_inside": m["jnd_inside"], "outage_ms_p99": m["outage_ms_p99"],
            "jnd_inside_lossless": m["jnd_inside_lossless"],
            "contact_losses": m["contact_losses"],
            "oscillation_beyond": m["oscillation_beyond_lossless"],
            "task": _task_score(m["task"]),
            "lost_backward": m["packets"]["lost_backward"] / run.t.size,
            "lost_forward": m["packets"]["lost_forward"] / run.t.size,
            "min_energy_j": float(run.channel_energy_j.min())}


def operating_points(rt: Runtime, done: dict) -> tuple[list[float], float, dict]:
    """(the SNRs, the middle one of those below the lowest minimum SNR, each receiver's
    open-loop minimum SNR) from the ``min_snr`` result."""
    ms = (done or {}).get("min_snr")
    if ms is None:
        raise XhapError("the closed-loop experiment needs the min_snr experiment's result")
    mcs, T = rt.cfg.experiments.min_snr_mcs[0], rt.cfg.restoration.headline
    own = {}
    for n in rt.names:
        c = ms.curve(mcs, n, "paper")
        if c is not None and c.has(T):
            own[n] = float(c.at(T)[0])
    if not own:
        raise XhapError(f"the min_snr result has no receiver at T = {T:g} N for {mcs}")
    lo = min(own.values())
    below = sorted({round(lo - b, 2) for b in rt.cfg.loop.snr_below_db}, reverse=True)
    pts = set(below) | ({round(own["zoh"], 2)} if "zoh" in own else set())
    return sorted(pts, reverse=True), below[len(below) // 2], own


def run(rt: Runtime, executor: Executor | None = None, done=None) -> ClosedLoopResult:
    if rt.cfg.data.source:
        raise XhapError("the closed-loop experiment re-simulates the built-in world's "
                        "sessions: it does not run on a recorded dataset (data.source)")
    if not loss_model(rt.cfg.link).snr_driven:
        raise XhapError("the closed-loop experiment sweeps the mean SNR: it needs an "
                        "SNR-driven loss model")
    lc = rt.cfg.loop
    bad = [x for x in lc.passivities if x not in PASSIVITY]
    if bad:                                   # named before any point runs
        raise ConfigError("loop.passivities", f"must name passivity controllers "
                                              f"({', '.join(PASSIVITY.names())}), got {bad[0]!r}")
    ex = executor or Executor(1)
    snrs, s_mid, own = operating_points(rt, done)
    delays = list(lc.delays_ms)
    d_mid = delays[len(delays) // 2]
    acts = list(lc.activities or ACTIVITIES)
    grid = [(s, d_mid) for s in snrs] + [(s_mid, d) for d in delays if d != d_mid]
    # the receivers innermost: consecutive tasks share their lossless loop (_REFS)
    tasks = [(n, a, k, s, d, pas) for pas in lc.passivities for s, d in grid for a in acts
             for k in range(lc.seeds) for n in rt.names]
    vals = ex.map(point, rt.spec, tasks)
    rows = tuple(Row(*t, **{f: _num(v[f]) for f in FIELDS}) for t, v in zip(tasks, vals))
    ranks = {}
    mt = (done or {}).get("model_table")
    if mt is not None:
        ranks["Table II MSE"] = {n: float(mt.table_rows[n]["mse"]) for n in rt.names
                                 if n in mt.table_rows}
    ranks["minimum SNR"] = own
    return ClosedLoopResult(tuple(rt.names), tuple(acts), lc.seeds, tuple(snrs),
                            tuple(delays), tuple(lc.passivities), s_mid, d_mid,
                            lc.duration_s, rows, {k: dict(v) for k, v in ranks.items()})


@dataclass(frozen=True)
class Row:
    model: str
    activity: str
    seed: int
    snr_db: float
    delay_ms: float
    passivity: str
    generated_j: float
    generated_beyond_j: float     # beyond the lossless loop's (the delay's own share)
    generated_share: float
    rms_n: float
    contact_rms_n: float
    jnd_inside: float
    outage_ms_p99: float
    jnd_inside_lossless: float
    contact_losses: float
    oscillation_beyond: float
    task: float
    lost_backward: float
    lost_forward: float
    min_energy_j: float


def kendall(a: dict, b: dict) -> tuple[float, int]:
    """Kendall's tau between two scores of the same receivers (lower is better in both),
    and how many receivers they share."""
    from scipy.stats import kendalltau

    common = [n for n in a if n in b]
    if len(common) < 2:
        return float("nan"), len(common)
    tau = kendalltau([a[n] for n in common], [b[n] for n in common]).statistic
    return float(tau), len(common)


@dataclass(frozen=True)
class ClosedLoopResult:
    key: ClassVar[str] = "closed_loop"
    title: ClassVar[str] = "The receivers inside the teleoperation loop"
    models: tuple[str, ...] = ()
    activities: tuple[str, ...] = ()
    seeds: int = 1
    snrs_db: tuple[float, ...] = ()
    delays_ms: tuple[float, ...] = ()
    passivities: tuple[str, ...] = ()
    snr_mid_db: float = 0.0
    delay_mid_ms: float = 0.0
    duration_s: float = 0.0
    rows: tuple[Row, ...] = ()
    open_loop: dict | None = None       # ranking name -> {model: score (lower better)}

    def cell(self, model, snr, delay, passivity, f: str) -> tuple[float, float]:
        """(mean over activities and seeds, std over the seeds of the activity means)."""
        rs = [r for r in self.rows if (r.model, r.snr_db, r.delay_ms, r.passivity)
              == (model, snr, delay, passivity)]
        per = []
        for k in range(self.seeds):        # NaN (nothing to judge) is left out of the means
            v = [getattr(r, f) for r in rs if r.seed == k]
            v = [x for x in v if np.isfinite(x)]
            if v:
                per.append(float(np.mean(v)))
        if not per:
            return float("nan"), float("nan")
        return float(np.mean(per)), float(np.std(per))

    def closed_ranking(self, f: str = "rms_n") -> dict:
        return {n: self.cell(n, self.snr_mid_db, self.delay_mid_ms, "none", f)[0]
                for n in self.models}

    def to_json(self) -> dict:
        return {"models": list(self.models), "activities": list(self.activities),
                "seeds": self.seeds, "snrs_db": list(self.snrs_db),
                "delays_ms": list(self.delays_ms), "passivities": list(self.passivities),
                "snr_mid_db": self.snr_mid_db, "delay_mid_ms": self.delay_mid_ms,
                "duration_s": self.duration_s, "open_loop": self.open_loop or {},
                "rows": [{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                          for k, v in r.__dict__.items()} for r in self.rows]}

    def table(self) -> Table:
        return Table("closed_loop", tuple(Row.__dataclass_fields__),
                     tuple(tuple(r.__dict__.values()) for r in self.rows))

    def _points(self):
        return [(s, self.delay_mid_ms) for s in self.snrs_db] + \
            [(self.snr_mid_db, d) for d in self.delays_ms if d != self.delay_mid_ms]

    def figures(self, out: Path) -> list[Path]:
        paths = []
        # log axes: TDPA's cost (tenths of a newton) would hide the receivers' differences
        # (thousandths) on a linear one; the energy beyond the lossless loop's may be negative
        for f, name, ylab, log in (("rms_n", "closed_loop_transparency", "transparency RMS (N)",
                                    "log"),
                                   ("generated_beyond_j", "closed_loop_energy",
                                    "energy generated beyond the lossless loop's (J)",
                                    "symlog")):
            def draw(ax, f=f, ylab=ylab, log=log):
                for n in self.models:
                    for pas, ls in zip(self.passivities, ("-", "--", ":", "-.")):
                        y = [self.cell(n, s, self.delay_mid_ms, pas, f)[0]
                             for s in self.snrs_db]
                        ax.plot(self.snrs_db, np.maximum(y, 1e-9) if log == "log" else y,
                                ls=ls, marker="o", ms=3, color=color(n), label=f"{n} ({pas})")
                if log == "log":
                    ax.set_yscale("log")
                else:
                    ax.set_yscale("symlog", linthresh=1e-6)
                ax.set_xlabel(f"mean SNR (dB), one-way delay {self.delay_mid_ms:g} ms")
                ax.set_ylabel(ylab)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=5, ncol=2)
            paths.append(save_figure(out / f"{name}.png", draw))

        def by_delay(ax):
            for n in self.models:
                for pas, ls in zip(self.passivities, ("-", "--", ":", "-.")):
                    y = [self.cell(n, self.snr_mid_db, d, pas, "rms_n")[0]
                         for d in self.delays_ms]
                    ax.plot(self.delays_ms, np.maximum(y, 1e-9), ls=ls, marker="o", ms=3,
                            color=color(n), label=f"{n} ({pas})")
            ax.set_yscale("log")
            ax.set_xlabel(f"one-way delay (ms), mean SNR {self.snr_mid_db:g} dB")
            ax.set_ylabel("transparency RMS (N)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=5, ncol=2)
        paths.append(save_figure(out / "closed_loop_delay.png", by_delay))
        return paths

    def summary(self) -> list[str]:
        """The report's sentences, computed from the rows."""
        out = []
        closed = {n: v for n, v in self.closed_ranking().items() if np.isfinite(v)}
        if not closed:
            return ["No receiver has a transparency figure at the middle point."]
        best = min(closed, key=closed.get)
        at = f"at {self.snr_mid_db:g} dB and {self.delay_mid_ms:g} ms without control"
        out.append(f"In the loop the lowest transparency RMS {at} is {best}'s "
                   f"({closed[best]:.4f} N).")
        for name, score in (self.open_loop or {}).items():
            tau, k = kendall(score, closed)
            ob = min((n for n in score if n in closed), key=score.get, default=None)
            if k >= 2:
                out.append(f"Against the open-loop ranking by {name} ({k} receivers, best "
                           f"{ob}), Kendall's tau is {tau:+.2f}"
                           + (": the closed loop keeps its best receiver."
                              if ob == best else f": the closed loop picks {best} instead."))
        if "zoh" in self.models and best != "zoh" and self.seeds > 1:
            sep = []
            for s, d in self._points():
                for f in ("rms_n", "generated_beyond_j"):
                    (mh, sh), (mb, sb) = (self.cell("zoh", s, d, "none", f),
                                          self.cell(best, s, d, "none", f))
                    sep.append(abs(mh - mb) > sh + sb)
            out.append(f"The hold and {best} differ beyond the sum of their seed spreads in "
                       f"{sum(sep)} of {len(sep)} (operating point, metric) pairs "
                       f"(transparency RMS and the energy generated beyond the lossless "
                       f"loop's, no control).")
        elif self.seeds <= 1:
            out.append("One seed: no spread is measured, so no difference is called "
                       "significant.")
        t = [r for r in self.rows if r.passivity == "tdpa"]
        if t:
            worst = min(r.min_energy_j for r in t)
            out.append(f"Under tdpa the lowest channel energy over all {len(t)} runs is "
                       f"{worst:.2e} J (a passive channel keeps it at or above 0).")
            s, d = self.snr_mid_db, self.delay_mid_ms
            c0 = self.cell(best, s, d, "none", "rms_n")[0]
            c1 = self.cell(best, s, d, "tdpa", "rms_n")[0]
            if np.isfinite(c0) and np.isfinite(c1):
                out.append(f"With tdpa, {best}'s transparency RMS at {s:g} dB and {d:g} ms is "
                           f"{c1:.4f} N against {c0:.4f} N without control.")
        for f, lim, what in (("rms_n", 0.0, "exactly transparent"),
                             ("jnd_inside", 1.0, "inside the JND all the time"),
                             ("contact_losses", 0.0, "without a contact loss")):
            at_lim = [(s, d) for s, d in self._points()
                      if all(self.cell(n, s, d, "none", f)[0] == lim for n in self.models)]
            if at_lim:
                out.append(f"At {', '.join(f'{s:g} dB/{d:g} ms' for s, d in at_lim)} every "
                           f"receiver is {what}: that metric is at its limit there.")
        return out

    def section(self, ctx: ReportContext) -> str:
        head = ["model", "SNR (dB)", "delay (ms)", "passivity", "lost (bwd)",
                "transparency RMS (N)", "generated (J)", "beyond lossless (J)",
                "JND inside (%)",
                "outage p99 (ms)", "contact losses", "task"]
        rows = []
        for n in self.models:
            for pas in self.passivities:
                for s, d in self._points():
                    c = {f: self.cell(n, s, d, pas, f) for f in (
                        "lost_backward", "rms_n", "generated_j", "generated_beyond_j",
                        "jnd_inside",
                        "outage_ms_p99", "contact_losses", "task")}
                    rows.append([n, f"{s:g}", f"{d:g}", pas,
                                 f"{100 * c['lost_backward'][0]:.2f} %",
                                 f"{c['rms_n'][0]:.4f} ± {c['rms_n'][1]:.4f}",
                                 f"{c['generated_j'][0]:.2e}",
                                 f"{c['generated_beyond_j'][0]:+.2e}",
                                 f"{100 * c['jnd_inside'][0]:.2f}",
                                 f"{c['outage_ms_p99'][0]:.1f}",
                                 f"{c['contact_losses'][0]:.2f}", f"{c['task'][0]:.3f}"])
        intro = (f"{len(self.activities)} activities x {self.seeds} seed(s), sessions of "
                 f"{self.duration_s:g} s, each beside its loop over a perfect link; mean over "
                 f"activities and seeds ± the spread over seeds.")
        return section(self.title, para(intro), table(head, rows),
                       *[para(s) for s in self.summary()])


EXPERIMENT = Experiment("closed-loop", "closed_loop", "the receivers in the closed loop", run,
                        needs=("min_snr", "model_table"), needs_snr=True, builtin_only=True)
