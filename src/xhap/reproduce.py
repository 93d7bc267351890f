"""``xhap reproduce``: every experiment of the paper, then report.html, results.json and one
CSV per experiment. A loop over :data:`xhap.experiments.EXPERIMENTS`."""

from __future__ import annotations

import platform
import time
from pathlib import Path

from . import __version__
from .config import QUICK, Config, to_dict
from .experiments import EXPERIMENTS, Executor, ReportContext, Runtime, plan
from .io import write_csv, write_json


def versions() -> dict:
    import numpy
    import scipy
    import torch

    return {"xhap": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "torch": torch.__version__,
            "machine": f"{platform.machine()} {platform.processor()}".strip()}


def run_all(cfg: Config, out: str | Path, quick: bool = False, scheduler: str | None = None,
            weights_dir: str | None = None, only=None, progress=print) -> dict:
    """Run the experiments named in ``only`` (keys or CLI names; default all) and what they
    need; write results.json, one CSV per experiment, the figures (PNG) and report.html into
    ``out``. Returns the results.json content."""
    from .report import write_report

    if quick:
        cfg = cfg.replace(**QUICK)
    out = Path(out)
    t0 = time.perf_counter()

    def step(name):
        progress(f"[{time.perf_counter() - t0:6.1f} s] {name}")

    todo = plan(EXPERIMENTS, set(only) if only else {e.key for e in EXPERIMENTS})
    step("loading the default dataset and the estimators")
    rt = Runtime.create(cfg, weights_dir=weights_dir, progress=progress)
    ex = Executor(cfg.experiments.workers, scheduler)
    done: dict = {}
    try:
        for e in todo:
            step(e.title)
            done[e.key] = e.run(rt, ex, done)
    finally:
        ex.close()
    res: dict = {"quick": quick, **{k: r.to_json() for k, r in done.items()},
                 "config": to_dict(cfg), "versions": versions(),
                 "seconds": time.perf_counter() - t0}
    step("writing results.json and report.html")
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "results.json", res)
    for r in done.values():
        t = r.table()
        write_csv(out / f"{t.name}.csv", list(t.header), t.rows)
    write_report(list(done.values()), ReportContext(cfg, quick), out, res["versions"])
    step(f"done: {out / 'report.html'}")
    return res
