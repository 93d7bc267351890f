"""report.html: every table and figure, with the paper's number beside each of ours and one
sentence on each difference. Figures are embedded (base64), so the file stands alone."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from ..io import write_text
from ..metrics import TABLE_KEYS
from . import paper
from .figures import draw_all

LABELS = {"dyn_push": "Dyn. Push", "dyn_tap": "Dyn. Tap", "rb_inter": "RB Inter.",
          "rb_push_hold": "RB P&H", "rb_tap": "RB Tap"}
WHY_DATA = ("our traces are simulated (docs/data.md) and each model trained for at most 30 "
            "minutes on 2 CPU cores, so absolute accuracies are not comparable with the "
            "paper's Phantom Omni recordings; compare the rankings")


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<figure><img src="data:image/png;base64,{data}" alt="{path.stem}">' \
           f"<figcaption>{html.escape(path.stem)}</figcaption></figure>"


def _table(header, rows) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _diff(ours, theirs, unit="", fmt="{:.2f}") -> str:
    if theirs is None or ours is None:
        return "n/a"
    return f"{fmt.format(ours)}{unit} vs paper {fmt.format(theirs)}{unit} " \
           f"({'+' if ours - theirs >= 0 else ''}{fmt.format(ours - theirs)}{unit})"


def _sec(title, *parts) -> str:
    return f"<section><h2>{html.escape(title)}</h2>{''.join(parts)}</section>"


def _p(text) -> str:
    return f"<p>{text}</p>"


def model_section(res) -> str:
    t = res["model_table"]["table"]
    parts = []
    for key in TABLE_KEYS:
        rows = []
        for a in [*LABELS, "average"]:
            row = [LABELS.get(a, "Average")]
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
        parts.append(f"<h3>{key} ({unit})</h3>" + _table(["activity", *t], rows))
    cost = [[n, f"{t[n]['params']:,}",
             f"{paper.TABLE2['params_k'].get(n, '-')}K" if n in paper.TABLE2["params_k"]
             else "-",
             f"{t[n]['latency_p50_us']:.0f} / {t[n]['latency_p99_us']:.0f}",
             f"{paper.TABLE2['inference_ms_gpu'].get(n, '-')}",
             "-" if t[n].get("gpu_mb") is None else f"{t[n]['gpu_mb']:.1f}"] for n in t]
    parts.append("<h3>Model cost</h3>" + _table(
        ["model", "params", "paper params", "CPU latency p50/p99 (us, batch 1, 1 thread)",
         "paper inference (ms, GPU)", "GPU MB"], cost))
    parts.append(_p(f"Peak RSS of the whole reproduction process: "
                    f"{res['model_table']['peak_rss_mb']:.0f} MB (paper, per model: "
                    f"{paper.TABLE2['ram_mb']['xhap']} MB for xHAP)."))
    best = min(t, key=lambda n: t[n]["mse"])
    floor = min((n for n in t if n in ("zoh", "linear", "ridge")), key=lambda n: t[n]["mse"],
                default=None)
    s = f"Lowest MSE: <b>{best}</b> ({t[best]['mse']:.3e} N^2)."
    if floor:
        s += f" Best classical receiver: <b>{floor}</b> ({t[floor]['mse']:.3e} N^2)."
        for n in ("xhap", "tcn", "convlstmtran"):
            if n in t:
                s += f" {n}: {t[floor]['mse'] / t[n]['mse']:.2f}x lower MSE than {floor}."
    if "xhap" in t:
        s += (f" xHAP average restoration at 0.1 N: {100 * t['xhap']['restoration_01']:.1f} % "
              f"vs paper 99.9 %; the difference: {WHY_DATA}.")
    parts.append(_p(s))
    return _sec("Table II: estimation accuracy and model cost", *parts)


def min_snr_section(res) -> str:
    parts = []
    for mcs, models in res["min_snr"].items():
        rows = []
        for n, entries in models.items():
            if n == "deployable":
                continue
            e = min(entries, key=lambda r: abs(r["threshold"] - 0.1))
            pv = paper.MIN_SNR_QPSK_T01.get(n) if mcs.startswith("qpsk") else None
            dep = models.get("deployable", {}).get(n)
            dv = min(dep, key=lambda r: abs(r["threshold"] - 0.1))["min_snr_db"] if dep else None
            rows.append([n, f"{e['min_snr_db']:.2f} ± {e['spread_db']:.2f}",
                         "-" if dv is None else f"{dv:.2f}",
                         "-" if pv is None else f"{pv:.2f}",
                         "-" if pv is None else _diff(e["min_snr_db"], pv, " dB")])
        parts.append(f"<h3>{mcs}, T_thr = 0.1 N</h3>" + _table(
            ["model", "min SNR (dB, paper mode, mean ± std over seeds)",
             "deployable mode (dB)", "paper (dB)", "difference"], rows))
    q = res["min_snr"].get("qpsk:0.602", {})
    if "baseline" in q:
        b = min(q["baseline"], key=lambda r: abs(r["threshold"] - 0.1))["min_snr_db"]
        s = (f"No-restoration baseline: {_diff(b, 30.82, ' dB')}; the FEC heuristic is "
             f"calibrated to the paper's 30.82 dB (docs/link-model.md), the rest is the seed "
             f"spread.")
        if "xhap" in q:
            x = min(q["xhap"], key=lambda r: abs(r["threshold"] - 0.1))["min_snr_db"]
            s += (f" xHAP gains {b - x:.2f} dB over the baseline at 0.1 N (paper 10.91 dB); the "
                  f"gain follows the estimator's restoration rate at 0.1 N on our data.")
        q16 = res["min_snr"].get("16qam:0.658", {})
        if "xhap" in q and "xhap" in q16:
            x16 = min(q16["xhap"], key=lambda r: abs(r["threshold"] - 0.1))["min_snr_db"]
            s += (f" 16QAM R=0.658 needs {x16 - x:.2f} dB more than QPSK with xHAP (paper: "
                  f"~{paper.XHAP_16QAM_EXTRA_DB:.0f} dB); with the Es/N0 reading of the BER "
                  f"forms 16QAM costs about 7 dB at equal coding gain.")
        parts.append(_p(s))
    return _sec("Minimum SNR versus restoration threshold (fig. snr_vs_threshold)", *parts)


def coverage_section(res) -> str:
    c = res["coverage"]
    rows = [[n, f"{r['snr_req_db']:.2f}", f"{r['d_max_m']:.1f}",
             f"{100 * r['gain_vs_baseline']:+.0f} %",
             f"{paper.COVERAGE_DMAX.get(n, '-')}"] for n, r in c["models"].items()]
    s = ""
    if "baseline" in c["models"] and "xhap" in c["models"]:
        s = (f"d_max baseline {_diff(c['models']['baseline']['d_max_m'], 94.5, ' m', '{:.1f}')}"
             f"; xHAP {_diff(c['models']['xhap']['d_max_m'], 224.8, ' m', '{:.1f}')}. d_max "
             f"follows from the minimum SNRs above through the 3GPP UMa budget with the "
             f"standard NLOS formula; the optional one (coverage.nlos_model = \"optional\"), "
             f"which the paper's numbers suggest it used, turns the paper's 30.82 and 19.91 dB "
             f"into 95.5 and 212.6 m (docs/link-model.md).")
    return _sec("Coverage versus cell-edge distance (fig. cell-edge)",
                _table(["model", "SNR_req (dB)", "d_max at p_cov 0.99 (m)", "vs baseline",
                        "paper d_max (m)"], rows), _p(s))


def mcs_section(res) -> str:
    m = res["mcs"]
    rows = []
    for p in m["points"]:
        ok = [T for T, v in zip(m["thresholds"], p["effective_plr"]) if v <= 1e-5]
        rows.append([p["model"], p["mcs"], f"{p['snr_db']:g}", p["mode"],
                     f"{p['raw_plr']:.2e}", f"{min(ok):g}" if ok else "not met"])
    s = ("Paper: at 20 dB QPSK, xHAP meets 1e-5 at T_thr ≈ 0.1, TCN at ≈ 0.5, ConvLSTMTran "
         "never; at 30 dB 16QAM R=0.658 xHAP ≈ 0.1, TCN ≈ 0.2, ConvLSTMTran ≈ 0.6. Our "
         "thresholds follow each estimator's error distribution on the simulated traces "
         f"(Table II above); {WHY_DATA}.")
    return _sec("Effective PLR versus threshold and MCS (fig. MCS_all)",
                _table(["model", "MCS", "SNR (dB)", "mode", "raw PLR",
                        "smallest T_thr meeting 1e-5 (N)"], rows), _p(s))


def burst_section(res) -> str:
    from ..experiments.burst import max_tolerated

    b = res["burst"]
    rows = []
    for p in b["points"]:
        for j, T in enumerate(b["thresholds"]):
            mx = max_tolerated(p["by_length"], j, 1e-5)
            pv = paper.BURST_MAX.get((int(p["snr_db"]), T)) if p["model"] == "xhap" else None
            rows.append([p["model"], f"{p['snr_db']:g}", f"{T:g}", p["mode"], mx,
                         "-" if pv is None or p["mode"] != "paper" else pv])
    s = ("The longest forced burst that still meets effective PLR 1e-5. Autoregressive "
         "restoration feeds each estimate back into the window, so errors compound with the "
         f"burst length; the tolerated length depends on each estimator's multi-step accuracy on "
         f"our traces; {WHY_DATA}. At 30 dB the channel opens only a handful of loss events in "
         f"{b['steps']:,} steps, so those rows rest on few bursts (raise "
         f"experiments.sweep_steps for tighter figures).")
    return _sec("Consecutive burst errors (fig. burst_error)",
                _table(["model", "SNR (dB)", "T_thr (N)", "mode", "max burst meeting 1e-5",
                        "paper (xHAP)"], rows), _p(s))


def capacity_section(res) -> str:
    c = res["capacity"]
    rows = [[n, f"{r['snr_db']:g}", *r["admitted"]] for n, r in c["models"].items()]
    s = (f"Resource model '{c['resource_model']}': each 256-bit packet takes "
         f"{c['res_per_copy']} resource elements per diversity copy, the band B x 1 ms; "
         f"{c['steps_per_user']:,} steps per user. Paper: {paper.CAPACITY['baseline_30db_users']}"
         f" users at 30 dB without restoration, +{100 * paper.CAPACITY['xhap_gain']:.1f} % with "
         f"xHAP at 20 dB, under a resource model it does not state.")
    b = c["models"].get("baseline", {}).get("admitted")
    x = c["models"].get("xhap", {}).get("admitted")
    if b and x and b[-1]:
        s += f" Ours at the widest band: baseline {b[-1]}, xHAP {x[-1]} " \
             f"({100 * (x[-1] / b[-1] - 1):+.1f} %)."
    s += (" A user is admitted only if it meets 1e-5 on its own channel: where an estimator's "
          "minimum SNR (above) exceeds the SNR of this experiment, no user is admitted at any "
          "bandwidth.")
    return _sec("Network capacity (fig. network_capacity)",
                _table(["model", "SNR (dB)", *[f"{w:g} MHz" for w in c["bandwidths_mhz"]]],
                       rows), _p(s))


CSS = """body{font-family:sans-serif;max-width:1150px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:13px}td,th{border:1px solid #bbb;
padding:3px 7px;text-align:right}th{background:#eee}.p{color:#777;font-size:11px}
figure{margin:1em 0}img{max-width:100%}figcaption{color:#555;font-size:12px}"""


def write_report(res: dict, out: str | Path) -> Path:
    out = Path(out)
    figs = {p.stem: p for p in draw_all(res, out)}
    sec = []
    if "model_table" in res:
        sec.append(model_section(res) + "".join(
            _img(figs[k]) for k in ("estimated_vs_truth", "mse_models", "rolling_mse",
                                    "restoration_rate_vs_threshold", "easy_hard",
                                    "force_dynamics") if k in figs))
    if "min_snr" in res:
        sec.append(min_snr_section(res) + _img(figs["snr_vs_threshold"]))
    if "coverage" in res:
        sec.append(coverage_section(res) + _img(figs["cell_edge"]))
    if "mcs" in res:
        sec.append(mcs_section(res) + _img(figs["mcs_all"]))
    if "burst" in res:
        sec.append(burst_section(res) + _img(figs["burst_error"]))
    if "capacity" in res:
        sec.append(capacity_section(res) + _img(figs["network_capacity"]))
    meta = res.get("versions", {})
    head = (f"<h1>xhap reproduction report</h1><p>xHAP (Kokkinis, Iosifidis, Zhang): every "
            f"table and figure, ours beside the paper's. Mode: "
            f"{'quick' if res.get('quick') else 'full'}; {html.escape(str(meta))}. Paper "
            f"mode restores a loss only if its error is within T_thr (an oracle rule); "
            f"deployable mode always pushes the estimate.</p>")
    doc = (f"<!doctype html><html><head><meta charset=utf-8><title>xhap report</title>"
           f"<style>{CSS}</style></head><body>{head}{''.join(sec)}</body></html>")
    return write_text(out / "report.html", doc)
