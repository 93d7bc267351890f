"""Table II (estimation accuracy and model cost) and the data of the trace figures
(Estimated_vs_truth, MSE_models, rolling_mse, restoration_rate_vs_threshold, easy_hard,
force_dynamics).

Accuracy is measured on every ``VAL_STRIDE``-th validation window (as ``xhap evaluate`` and the
shipped manifests do); the rolling MSE then uses 5000 / stride windows, i.e. 5000 samples; the
excerpt figures use 4 contiguous seconds of the dynamic pushing trace.
"""

from __future__ import annotations

import numpy as np

from ..evaluation import VAL_STRIDE, gpu_memory_mb, latency, peak_rss_mb, windows_of
from ..metrics import by_activity, easy_hard, restoration_curve, rolling_mse
from .runtime import Runtime

CURVE_T = np.round(np.linspace(0.0, 0.3, 31), 4)


def model_table(rt: Runtime, latency_calls: int = 2000, stride: int = VAL_STRIDE) -> dict:
    E = rt.cfg.experiments
    w = windows_of(rt.val, rt.L, stride=stride)
    y, acts = w.target, w.activity
    table, figs = {}, {"curve_thresholds": CURVE_T.tolist(), "stride": stride, "models": {}}
    names = list(E.estimators)
    present = set(acts.tolist())
    for name in names:
        est = rt.estimator(name)
        pred = est.predict(w.force, w.operator)
        m = by_activity(pred, y, acts)
        m["params"] = est.num_params()
        m.update(latency(est, rt.L, calls=latency_calls))
        m["gpu_mb"] = gpu_memory_mb(est, rt.L)
        table[name] = m
        f = {}
        for a in ("dyn_push", "rb_push_hold"):
            if a in present:
                k = acts == a
                f[a] = {"rolling_mse": rolling_mse(pred[k], y[k], max(1, 5000 // stride)
                                                   ).tolist()[::5],
                        "restoration_curve": restoration_curve(pred[k], y[k], CURVE_T).tolist()}
        if "dyn_push" in present:
            k = acts == "dyn_push"
            eh = easy_hard(pred[k], y[k], 0.05, smooth=5)
            f["easy_hard"] = {"easy": eh["easy"], "hard": eh["hard"]}
            f["mse_dyn_push"] = float(((pred[k] - y[k]) ** 2).mean())
        figs["models"][name] = f
    act_list = [tr.activity for tr in rt.val]
    if "dyn_push" in act_list:                   # 4 s of the most active part of Dyn. Push
        s = act_list.index("dyn_push")
        force = rt.stream.segments[s][0]
        mag = np.linalg.norm(force, axis=1)
        win = min(4000, len(mag) - rt.L - 1)
        act = np.convolve(np.abs(np.diff(mag, prepend=mag[0]))[rt.L:], np.ones(win), "valid")
        a0 = int(np.argmax(act)) + rt.L
        pos = np.arange(a0, a0 + win)
        preds = {n: rt.restorer(n).cache.segment(s, pos) for n in names}
        figs["excerpt"] = {"activity": "dyn_push", "start": a0, "truth": mag[pos].tolist(),
                           "models": {n: np.linalg.norm(p, axis=1).tolist()
                                      for n, p in preds.items()}}
        if "xhap" in preds:
            e = np.abs(preds["xhap"] - force[pos]).mean(axis=1)
            figs["excerpt"]["xhap_hard"] = (np.convolve(e, np.ones(50) / 50, "same")
                                            > 0.05).tolist()
    return {"table": table, "figures": figs, "peak_rss_mb": peak_rss_mb(),
            "windows": int(y.shape[0])}
