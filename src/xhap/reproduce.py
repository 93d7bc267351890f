"""``xhap reproduce``: every experiment of the paper, then report.html and results.json."""

from __future__ import annotations

import platform
import time
from pathlib import Path

from . import __version__
from .config import QUICK, Config, to_dict
from .experiments import (
    Executor,
    Runtime,
    burst_error,
    cell_edge,
    min_snr_vs_threshold,
    model_table,
    network_capacity,
    plr_vs_threshold,
)
from .io import write_json

EXPERIMENTS = ("model_table", "min_snr", "coverage", "mcs", "burst", "capacity")


def versions() -> dict:
    import numpy
    import scipy
    import torch

    return {"xhap": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "torch": torch.__version__,
            "machine": f"{platform.machine()} {platform.processor()}".strip()}


def run_all(cfg: Config, out: str | Path, quick: bool = False, scheduler: str | None = None,
            weights_dir: str | None = None, only: tuple = EXPERIMENTS,
            progress=print) -> dict:
    """Run the experiments in ``only``; write results.json, one CSV per experiment, the figures
    (PNG) and report.html into ``out``."""
    from .report import write_report

    if quick:
        cfg = cfg.replace(**QUICK)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def step(name):
        progress(f"[{time.perf_counter() - t0:6.1f} s] {name}")

    step("loading the default dataset and the estimators")
    rt = Runtime.create(cfg, weights_dir=weights_dir, progress=progress)
    ex = Executor(cfg.experiments.workers, scheduler)
    res: dict = {"quick": quick}
    try:
        if "model_table" in only:
            step("Table II: estimation accuracy and model cost")
            res["model_table"] = model_table(rt, latency_calls=500 if quick else 2000)
        if "min_snr" in only or "coverage" in only:
            step("minimum SNR versus restoration threshold")
            res["min_snr"] = min_snr_vs_threshold(rt, ex)
        if "coverage" in only:
            step("coverage versus cell-edge distance")
            res["coverage"] = cell_edge(rt, res["min_snr"])
        if "mcs" in only:
            step("effective PLR versus threshold and MCS")
            res["mcs"] = plr_vs_threshold(rt, ex)
        if "burst" in only:
            step("burst errors")
            res["burst"] = burst_error(rt, ex)
        if "capacity" in only:
            step("network capacity")
            res["capacity"] = network_capacity(rt, ex)
    finally:
        ex.close()
    res["config"] = to_dict(cfg)
    res["versions"] = versions()
    res["seconds"] = time.perf_counter() - t0
    step("writing results.json and report.html")
    write_json(out / "results.json", res)
    write_csvs(res, out)
    write_report(res, out)
    step(f"done: {out / 'report.html'}")
    return res


def write_csvs(res: dict, out: Path) -> list[Path]:
    """One CSV per experiment beside results.json (flat tables of the headline numbers)."""
    from .io import write_csv
    from .metrics import TABLE_KEYS

    paths = []
    if "model_table" in res:
        t = res["model_table"]["table"]
        paths.append(write_csv(out / "model_table.csv", ["model", *TABLE_KEYS, "params",
                                                         "latency_p50_us", "latency_p99_us"],
                               [[n, *(m[k] for k in TABLE_KEYS), m["params"],
                                 m["latency_p50_us"], m["latency_p99_us"]]
                                for n, m in t.items()]))
    if "min_snr" in res:
        rows = []
        for mcs, models in res["min_snr"].items():
            for n, entries in models.items():
                groups = entries.items() if n == "deployable" else [(n, entries)]
                for name, rr in groups:
                    mode = "deployable" if n == "deployable" else "paper"
                    rows += [[mcs, name, mode, r["threshold"], r["min_snr_db"], r["spread_db"]]
                             for r in rr]
        paths.append(write_csv(out / "min_snr.csv", ["mcs", "model", "mode", "threshold",
                                                     "min_snr_db", "spread_db"], rows))
    if "coverage" in res:
        paths.append(write_csv(out / "coverage.csv", ["model", "snr_req_db", "d_max_m"],
                               [[n, r["snr_req_db"], r["d_max_m"]]
                                for n, r in res["coverage"]["models"].items()]))
    if "mcs" in res:
        m = res["mcs"]
        paths.append(write_csv(out / "mcs.csv", ["model", "mcs", "snr_db", "mode", "raw_plr",
                                                 *[f"eff_plr_T{T:g}" for T in m["thresholds"]]],
                               [[p["model"], p["mcs"], p["snr_db"], p["mode"], p["raw_plr"],
                                 *p["effective_plr"]] for p in m["points"]]))
    if "burst" in res:
        b = res["burst"]
        rows = [[p["model"], p["snr_db"], p["mode"], int(k), T, v["effective_plr"][j]]
                for p in b["points"] for k, v in p["by_length"].items()
                for j, T in enumerate(b["thresholds"])]
        paths.append(write_csv(out / "burst.csv", ["model", "snr_db", "mode", "burst_length",
                                                   "threshold", "effective_plr"], rows))
    if "capacity" in res:
        c = res["capacity"]
        paths.append(write_csv(out / "capacity.csv", ["model", "snr_db", *[
            f"users_{w:g}MHz" for w in c["bandwidths_mhz"]]], [[n, r["snr_db"], *r["admitted"]]
                                                               for n, r in c["models"].items()]))
    return paths
