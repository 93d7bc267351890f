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
    """Run the experiments in ``only``; write results.json and report.html into ``out``."""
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
    write_report(res, out)
    step(f"done: {out / 'report.html'}")
    return res
