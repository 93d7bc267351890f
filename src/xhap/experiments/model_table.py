"""Table II (estimation accuracy and model cost) and the data of the trace figures
(Estimated_vs_truth, MSE_models, rolling_mse, restoration_rate_vs_threshold, easy_hard,
force_dynamics).

Accuracy is measured on every ``stride``-th validation window (as ``xhap evaluate`` and the
shipped manifests do), each estimator fed its own window length on the same targets. The
rolling MSE averages ``ROLLING_SAMPLES`` samples and is kept every ``ROLLING_KEEP``-th value;
the result records the time step between kept values. The excerpt figures use 4 contiguous
seconds of the most active part of the dynamic pushing trace.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..activities import ACTIVITY_LABELS
from ..estimators import window_of
from ..evaluation import (
    VAL_STRIDE,
    best_receivers,
    horizon,
    restored_blocks,
    selection_verdict,
    windows_for,
)
from ..metrics import TABLE_KEYS, by_activity, easy_hard, restoration_curve, rolling_mse
from ..realtime.cost import gpu_memory_mb, latency, peak_rss_mb
from ..report import compare, paper
from ..report.html import WHY_DATA, para, section, table
from ..score_cache import ScoreCache, data_hash
from ..windows import WindowSet
from .base import Experiment, ReportContext, Table
from .model_figures import FIGURE_ACTIVITIES, ROLLING_SAMPLES, draw_all
from .runtime import Runtime

CURVE_T = np.round(np.linspace(0.0, 0.3, 31), 4)
ROLLING_KEEP = 5
EXCERPT_ACTIVITY = "dyn_push"
EXCERPT_SAMPLES = 4000
EASY_HARD_SAMPLES = 6_000       # consecutive samples per reported session (6 s)
EASY_HARD_SHARE = 0.1           # the hard regions: each model's worst tenth


def _figure_data(pred, y, acts, stride: int) -> dict:
    f = {}
    present = set(acts.tolist())
    for a in FIGURE_ACTIVITIES:
        if a in present:
            k = acts == a
            f[a] = {"rolling_mse": rolling_mse(pred[k], y[k], max(1, ROLLING_SAMPLES // stride)
                                               ).tolist()[::ROLLING_KEEP],
                    "restoration_curve": restoration_curve(pred[k], y[k], CURVE_T).tolist()}
    if EXCERPT_ACTIVITY in present:
        k = acts == EXCERPT_ACTIVITY
        f["mse_dyn_push"] = float(((pred[k] - y[k]) ** 2).mean())
    return f


def _easy_hard(rt: Runtime, name: str) -> dict:
    """Sec. IV-C on consecutive samples (rate and jerk need them; Table II's windows are
    strided): the first EASY_HARD_SAMPLES one-step predictions of every reported session,
    hard = the 50-sample mean error in the model's top EASY_HARD_SHARE (metrics.easy_hard)."""
    L = max(rt.window(n) for n in rt.names)
    preds, trues = [], []
    for s, seg in enumerate(rt.stream.segments):
        force = seg[0]
        pos = np.arange(L, min(len(force), L + EASY_HARD_SAMPLES))
        preds.append(rt.restorer(name).cache.segment(s, pos))
        trues.append(force[pos])
    eh = easy_hard(preds, trues, threshold=None, hard_share=EASY_HARD_SHARE)
    return {"easy": eh["easy"], "hard": eh["hard"], "threshold": eh["threshold"],
            "samples": int(sum(len(t) for t in trues))}


def _excerpt(rt: Runtime, hard_threshold: float = 0.05) -> dict | None:
    """4 s of the most active part of the dynamic pushing trace: truth and every estimate,
    and xHAP's hard regions (its 50-sample mean error above ``hard_threshold``)."""
    act_list = [tr.activity for tr in rt.reported]
    if EXCERPT_ACTIVITY not in act_list:
        return None
    s = act_list.index(EXCERPT_ACTIVITY)
    force = rt.stream.segments[s][0]
    mag = np.linalg.norm(force, axis=1)
    L = max(rt.window(n) for n in rt.names)
    win = min(EXCERPT_SAMPLES, len(mag) - L - 1)
    act = np.convolve(np.abs(np.diff(mag, prepend=mag[0]))[L:], np.ones(win), "valid")
    a0 = int(np.argmax(act)) + L
    pos = np.arange(a0, a0 + win)
    preds = {n: rt.restorer(n).cache.segment(s, pos) for n in rt.names}
    ex = {"activity": EXCERPT_ACTIVITY, "start": a0, "truth": mag[pos].tolist(),
          "models": {n: np.linalg.norm(p, axis=1).tolist() for n, p in preds.items()}}
    if "xhap" in preds:
        e = np.abs(preds["xhap"] - force[pos]).mean(axis=1)
        ex["xhap_hard"] = (np.convolve(e, np.ones(50) / 50, "same") > hard_threshold).tolist()
    return ex


def _stream_positions(rt: Runtime, L: int, stride: int) -> np.ndarray:
    """Positions in ``rt.stream`` of the targets of ``windows_for(..., rt.reported, L, stride)``
    (window k of a session targets its sample L + k)."""
    ws = WindowSet(rt.reported, L, 1, stride=stride)
    return rt.stream.starts[ws.session] + L + ws.local


def row(est, metrics: dict, windows: int, L: int, calls: int) -> dict:
    """One Table II row: the accuracy ``metrics`` of ``est``'s one-step estimates
    (:func:`xhap.metrics.by_activity`) with its parameters, window and batch-1 latency. The one
    definition of a row: ``xhap reproduce``'s Table II and ``xhap evaluate`` both build theirs
    here."""
    m = dict(metrics)
    m.update(params=est.num_params(), windows=int(windows), window=window_of(est, L))
    m.update(latency(est, L, calls=calls))
    return m


def sessions_hash(traces) -> str:
    """The score cache's data key of whole sessions (the horizon's bursts are cut from them)."""
    return data_hash(*[a for t in traces for a in (t.force, t.operator)],
                     [t.activity for t in traces])


def horizon_settings(L: int, stride: int) -> dict:
    """The score cache's settings key of a burst horizon (``reproduce`` and ``evaluate``)."""
    return {"window": L, "stride": stride}


def horizon_scores(cache: ScoreCache, est, traces, on: str, L: int, stride: int) -> dict:
    """The burst horizon of ``est`` on ``traces`` (``on``: their data hash), from the score
    cache when it has them."""
    return cache.get_or("horizon", est, on, horizon_settings(L, stride),
                        lambda: horizon(est, traces, L, stride=stride))


def run(rt: Runtime, executor=None, done=None, latency_calls: int | None = None,
        stride: int = VAL_STRIDE) -> ModelTableResult:
    calls = latency_calls or rt.cfg.experiments.latency_calls
    ests = {n: rt.estimator(n) for n in rt.names}
    w = windows_for(ests.values(), rt.reported, rt.L, stride=stride)
    y, acts = w.target, w.activity
    pos = _stream_positions(rt, w.L, stride)
    hs = rt.cfg.experiments.horizon_stride
    cache = ScoreCache(rt.cfg.compute.cache)
    on_val = sessions_hash(rt.reported) if cache.enabled and hs else ""
    rows, figs = {}, {}
    for name, est in ests.items():
        # the one-step predictions through the restorer's cache: the same windows as
        # evaluation.predict (bit-identical), and the searches' isolated losses at these
        # positions are then looked up, not recomputed
        pred = rt.restorer(name).cache.get(pos)
        m = row(est, by_activity(pred, y, acts), y.shape[0], rt.L, calls)
        m["blocks_005"] = restored_blocks(pred, y, acts)      # the verdict's spread
        m["gpu_mb"] = gpu_memory_mb(est, rt.L)
        rows[name] = m
        figs[name] = _figure_data(pred, y, acts, stride)
        figs[name]["easy_hard"] = _easy_hard(rt, name)
        if hs:
            figs[name]["horizon"] = horizon_scores(cache, est, rt.reported, on_val, rt.L, hs)
    rate = rt.reported[0].rate_hz if rt.reported else 1000.0
    verdict = selection_verdict(ests, rt.split, rt.L)      # never on the reported sessions
    return ModelTableResult(rows, figs, tuple(CURVE_T.tolist()), stride,
                            stride * ROLLING_KEEP / rate,
                            _excerpt(rt, figs.get("xhap", {}).get("easy_hard", {}).get(
                                "threshold", 0.05)), peak_rss_mb(),
                            int(y.shape[0]), verdict)


@dataclass(frozen=True)
class ModelTableResult:
    key: ClassVar[str] = "model_table"
    title: ClassVar[str] = "Table II: estimation accuracy and model cost"
    table_rows: dict = field(default_factory=dict)      # model -> metrics (by_activity + cost)
    figure_data: dict = field(default_factory=dict)     # model -> per-figure series
    curve_thresholds: tuple[float, ...] = ()
    stride: int = VAL_STRIDE
    rolling_step_s: float = 0.05                         # time between kept rolling-MSE values
    excerpt: dict | None = None
    peak_rss_mb: float = 0.0
    windows: int = 0
    verdict: dict = field(default_factory=dict)         # which receiver, on the selection split

    def to_json(self) -> dict:
        figs = {"curve_thresholds": list(self.curve_thresholds), "stride": self.stride,
                "rolling_step_s": self.rolling_step_s, "models": self.figure_data}
        if self.excerpt:
            figs["excerpt"] = self.excerpt
        return {"table": self.table_rows, "figures": figs, "peak_rss_mb": self.peak_rss_mb,
                "windows": self.windows, "verdict": self.verdict}

    def table(self) -> Table:
        return Table("model_table", ("model", *TABLE_KEYS, "params", "window",
                                     "latency_p50_us", "latency_p99_us"),
                     tuple((n, *(m[k] for k in TABLE_KEYS), m["params"], m["window"],
                            m["latency_p50_us"], m["latency_p99_us"])
                           for n, m in self.table_rows.items()))

    def figures(self, out: Path) -> list[Path]:
        return draw_all(self, out)

    def section(self, ctx: ReportContext) -> str:
        t = self.table_rows
        parts = []
        for key in TABLE_KEYS:
            rows = []
            for a in [*ACTIVITY_LABELS, "average"]:
                row = [ACTIVITY_LABELS.get(a, "Average")]
                for n in t:
                    v = t[n][key] if a == "average" else t[n]["per_activity"].get(a, {}).get(key)
                    if v is None:
                        row.append("-")
                        continue
                    cell = f"{v:.3e}" if key == "mse" else f"{100 * v:.1f}"
                    pv = paper.TABLE2.get(key, {}).get(n, {}).get(a) if key != "mse" else None
                    if pv is not None:
                        cell += f" <span class=p>(paper {pv:.1f})</span>"
                    row.append(cell)
                rows.append(row)
            unit = "N^2" if key == "mse" else "%"
            parts.append(f"<h3>{key} ({unit})</h3>" + table(["activity", *t], rows))
        pk = paper.TABLE2
        cost = [[n, f"{t[n]['params']:,}",
                 f"{pk['params_k'][n]}K" if n in pk["params_k"] else "-", t[n]["window"],
                 f"{t[n]['latency_p50_us']:.0f} / {t[n]['latency_p99_us']:.0f}",
                 f"{pk['inference_ms_gpu'].get(n, '-')}",
                 "-" if t[n].get("gpu_mb") is None else f"{t[n]['gpu_mb']:.1f}"] for n in t]
        parts.append("<h3>Model cost</h3>" + table(
            ["model", "params", "paper params", "window L",
             "CPU latency p50/p99 (us, batch 1, 1 thread)", "paper inference (ms, GPU)",
             "GPU MB"], cost))
        parts.append(para(f"Peak RSS of the whole reproduction process: {self.peak_rss_mb:.0f} "
                          f"MB (paper, per model: {pk['ram_mb']['xhap']} MB for xHAP)."))
        parts.append(self.easy_hard_section())
        parts.append(para(self.summary(ctx)))
        parts.append(para(self.horizon_summary()))
        return section(self.title, *parts)

    def easy_hard_section(self) -> str:
        """Sec. IV-C: force rate and jerk of each model's easy and hard regions (the
        dynamic pushing sessions), beside the paper's."""
        eh = {n: f["easy_hard"] for n, f in self.figure_data.items() if "easy_hard" in f}
        if not eh:
            return ""
        pe = paper.EASY_HARD
        rows = [[n, f"{100 * v['hard']['fraction']:.1f}",
                 f"{v['easy']['force_rate']:.4f}", f"{v['easy']['force_jerk']:.5f}",
                 f"{v['hard']['force_rate']:.4f}", f"{v['hard']['force_jerk']:.5f}"]
                for n, v in eh.items()]
        rows.append(["paper (xHAP, TCN)", "-", f"~{pe['easy']['force_rate']}",
                     f"&lt; {pe['easy']['force_jerk_below']}", f"~{pe['hard']['force_rate']}",
                     f"&lt; {pe['hard']['force_jerk_below']}"])
        ours = eh.get("xhap") or next(iter(eh.values()))
        who = "xhap" if "xhap" in eh else next(iter(eh))
        ratio = {k: ours[k]["force_rate"] / pe[k]["force_rate"] for k in ("easy", "hard")}
        within = {k: "within" if ours[k]["force_jerk"] < pe[k]["force_jerk_below"] else "above"
                  for k in ("easy", "hard")}
        s = (f"On {ours['samples']:,} consecutive samples of the reported sessions (hard: the "
             f"{100 * EASY_HARD_SHARE:.0f} % of samples with the largest 50-sample mean error; "
             f"the paper states no threshold), {who}'s regions have force rates "
             f"{ratio['easy']:.2f}x (easy) and {ratio['hard']:.2f}x (hard) the paper's; its "
             f"jerk is {within['easy']} the paper's easy bound and {within['hard']} its hard "
             f"bound.")
        return ("<h3>Easy and hard regions (Sec. IV-C)</h3>" + table(
            ["model", "hard share (%)", "easy rate (N/step)", "easy jerk (N/step^2)",
             "hard rate (N/step)", "hard jerk (N/step^2)"], rows) + para(s))

    def best(self) -> dict:
        """The verdict on the selection split; a result without one (made by hand, or before
        it was kept) ranks the reported rows and says so."""
        from ..estimators import REGISTRY

        if self.verdict:
            return self.verdict
        return {**best_receivers(self.table_rows, {n: REGISTRY[n].kind for n in self.table_rows
                                                   if n in REGISTRY}),
                "split": "test", "horizon": "one step ahead (an isolated loss, k = 1)"}

    def horizon_summary(self) -> str:
        """Which receiver to use, and who holds up longest during a burst."""
        if not self.table_rows:
            return ""
        b = self.best()
        s = (f"Which receiver to use (restoration at 0.05 N, then MSE, {b['horizon']}, on "
             f"the {'selection' if b['split'] == 'val' else b['split']} split): "
             f"<b>{b['overall']}</b> overall; per activity " + ", ".join(
                 f"{ACTIVITY_LABELS.get(a, a)} {n}" for a, n in b["per_activity"].items()) + ".")
        if "best_learned" in b:
            s += (f" The best learned model ({b['best_learned']}) "
                  f"{'beats' if b['learned_beats_classical'] else 'does not beat'} the best "
                  f"classical receiver ({b['best_classical']}) by more than the sampling spread "
                  f"({100 * b['margin']:+.2f} points, spread {100 * b['spread']:.2f}).")
        hz = {n: f["horizon"] for n, f in self.figure_data.items() if "horizon" in f}
        if hz:
            steps = next(iter(hz.values()))["steps"]
            k = steps.index(10) if 10 in steps else len(steps) - 1
            at = {n: h["restoration_005"][k] for n, h in hz.items()}
            top = compare.leaders(at, lower_is_better=False)
            s += (f" {steps[k]} samples into a burst, the most restored at 0.05 N: "
                  f"<b>{compare.names_phrase(top)}</b> ({100 * at[top[0]]:.1f} %; "
                  + ", ".join(f"{n} {100 * v:.1f} %" for n, v in at.items()) + ").")
        return s

    def summary(self, ctx: ReportContext | None = None) -> str:
        """Which estimator is most accurate, and how each learned one compares with the best
        classical receiver: direction and factor computed from the MSEs."""
        from ..estimators import REGISTRY

        t = self.table_rows
        if not t:
            return ""
        mse = {n: m["mse"] for n, m in t.items()}
        best = compare.best(mse)
        s = f"Lowest MSE: <b>{best}</b> ({mse[best]:.3e} N^2)."
        classical = {n: v for n, v in mse.items()
                     if n in REGISTRY and REGISTRY[n].kind != "learned"}
        learned = [n for n in mse if n in REGISTRY and REGISTRY[n].kind == "learned"]
        if classical:
            floor = compare.best(classical)
            s += f" Best classical receiver: <b>{floor}</b> ({mse[floor]:.3e} N^2)."
            for n in learned:
                s += f" {n}: {compare.factor(mse[n], mse[floor], 'MSE')} {floor}."
        if "xhap" in t:
            pv = paper.TABLE2["restoration_01"]["xhap"]["average"]
            s += (f" xHAP average restoration at 0.1 N: "
                  f"{compare.versus(100 * t['xhap']['restoration_01'], pv, ' %', '{:.1f}')}; "
                  f"{WHY_DATA}.")
        return s


EXPERIMENT = Experiment("models", "model_table", "Table II: estimation accuracy and model cost",
                        run)
