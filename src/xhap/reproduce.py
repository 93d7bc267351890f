"""``xhap reproduce``: every experiment of the paper, then report.html, results.json and one
CSV per experiment. A loop over :func:`xhap.experiments.experiments` (the built-in ones and the
installed packages')."""

from __future__ import annotations

import hashlib
import json
import platform
import time
from pathlib import Path

from . import __version__
from .config import QUICK, Config, to_dict
from .errors import XhapError, warn
from .experiments import Executor, ReportContext, Runtime, default_set, experiments, plan
from .experiments.point_cache import PointCache
from .io import write_csv, write_json
from .outputs import run_folder, seal


def versions() -> dict:
    import numpy
    import scipy
    import torch

    return {"xhap": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "torch": torch.__version__,
            "machine": f"{platform.machine()} {platform.processor()}".strip()}


def run_all(cfg: Config, out: str | Path, quick: bool = False, scheduler: str | None = None,
            weights_dir: str | None = None, only=None, progress=print,
            force: bool = False, command: str = "") -> dict:
    """Run the experiments named in ``only`` (keys or CLI names; default all) and what they
    need; write results.json, one CSV per experiment, the figures (PNG), report.html and, last,
    run.json (the files and their sha256) into ``out``. The folder is filled beside it and
    renamed into place when complete (:func:`xhap.outputs.run_folder`): an interrupted run
    leaves the previous one as it was; ``out`` must be new, empty or an earlier run, unless
    ``force``. Returns the results.json content."""
    if quick:
        cfg = cfg.replace(**QUICK)
    out = Path(out)
    for what, p in (("--weights-dir", weights_dir), ("--data", cfg.data.source)):
        if p and (Path(p).resolve() == out.resolve() or out.resolve() in Path(p).resolve().parents):
            raise XhapError(f"{what} {p} is inside --out {out}, which this run replaces when it "
                            f"completes: choose another --out (or move {p})")
    from .link import check_components, loss_model

    check_components(cfg.link)
    snr = loss_model(cfg.link).snr_driven
    every = experiments()          # the built-in ones and the installed packages'
    default, left_out = default_set(every, snr)
    for e in left_out if not only else ():
        warn(f"experiment {e.name!r} searches or sweeps the mean SNR: left out under "
             f"link.loss.model = {cfg.link.loss.model!r} ('losses' runs instead)")
    if cfg.data.source and not only:
        for e in every:
            if e.builtin_only and e.key in default:
                default.discard(e.key)       # not a fault of the user's: a note, not a warning
                progress(f"experiment {e.name!r} re-simulates the built-in world's "
                         f"sessions: left out on a recorded dataset")
    todo = plan(every, set(only) if only else default, snr, cfg.link.loss.model)
    with run_folder(out, force) as tmp:      # (an unknown experiment is refused before this)
        return _run_all(cfg, out, tmp, quick, scheduler, weights_dir, todo, progress, command)


def _run_all(cfg, out: Path, tmp: Path, quick, scheduler, weights_dir, todo, progress,
             command) -> dict:
    from .report import write_report

    t0 = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")

    def step(name):
        progress(f"[{time.perf_counter() - t0:6.1f} s] {name}")

    origin = weights_dir or "the shipped weights"
    if cfg.data.source and not weights_dir:
        weights_dir = str(tmp / "weights")
        origin = auto_train(cfg, weights_dir, step).replace(weights_dir, str(out / "weights"))
    step("loading the dataset and the estimators")
    rt = Runtime.create(cfg, weights_dir=weights_dir, progress=progress)
    points = PointCache(rt) if cfg.compute.cache else None
    ex = Executor(cfg.experiments.workers, scheduler, points)
    done: dict = {}
    try:
        for e in todo:
            step(e.title)
            done[e.key] = e.run(rt, ex, done)
    finally:
        ex.close()
    rt.warnings[:] = [w.replace(str(tmp), str(out)) for w in rt.warnings]   # the final path
    for w in rt.warnings:
        warn(w)
    res: dict = {"quick": quick, **{k: r.to_json() for k, r in done.items()},
                 "config": to_dict(cfg), "versions": versions(),
                 "dataset": rt.dataset.index(), "weights": origin,
                 "warnings": list(rt.warnings), "seconds": time.perf_counter() - t0,
                 "point_cache": ({"points": points.points, "hits": points.hits}
                                 if points is not None else None)}
    if points is not None and points.hits:
        step(f"{points.hits} of {points.points} experiment points read from the cache "
             f"({points.root}; --no-cache computes every one)")
    step("writing report.html, the CSVs and results.json")
    subject = (f"built-in {cfg.data.world} world" if rt.dataset.root is None
               else f"dataset {rt.dataset.name}")
    write_report(list(done.values()), ReportContext(cfg, quick), tmp, res["versions"],
                 intro=intro(rt, origin), subject=subject)
    for r in done.values():
        t = r.table()
        write_csv(tmp / f"{t.name}.csv", list(t.header), t.rows)
    write_json(tmp / "results.json", res)
    seal(tmp, {"command": command or "run_all", "config_sha256": hashlib.sha256(
        json.dumps(res["config"], sort_keys=True).encode()).hexdigest(),
        "versions": res["versions"], "started": started,
        "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z")})          # last: the run is complete
    step(f"done: {out / 'report.html'}")
    return res


def auto_train(cfg: Config, weights_dir: str, step) -> str:
    """Train every learned model (each for at most ``experiments.train_budget_min``) and fit
    the fitted ones on the configured dataset into ``weights_dir``; returns where the report
    says the weights came from."""
    from .datasets import open_dataset
    from .estimators import get
    from .training import train_into, trainable
    from .training.workflow import fixed_handovers

    budget = cfg.experiments.train_budget_min
    c = cfg.replace(**{"train.budget_min": budget})
    ds = open_dataset(c, progress=step)
    names = [n for n in trainable(None) if n in set(_names(cfg))]
    for n in names:
        step(f"training {n} on {ds.name} ({get(n).kind}"
             f"{f', at most {budget:g} min' if get(n).kind == 'learned' else ''})")
        train_into(n, ds, c, weights_dir)
    fixed_handovers(ds, c, weights_dir)          # the receivers without weights, alike
    return (f"trained here on this dataset into {weights_dir} (default recipe, at most "
            f"{budget:g} min per learned model)")


def _names(cfg: Config) -> tuple[str, ...]:
    from .estimators import resolve

    return resolve(cfg.experiments.estimators, "experiments.estimators")


def intro(rt, origin: str) -> str:
    """The report's first lines: the dataset, its sessions and splits, where the weights came
    from, and every warning about them."""
    from .report.html import esc

    ds, s = rt.dataset, rt.split
    parts = ds.index()["splits"]
    how = ", ".join(f"{a}: by {h}" for a, h in s.how.items())
    d = rt.cfg.data
    profile = f" ({esc(d.device)}, {esc(d.profile)} profile)" if d.world == "virtual" else ""
    world = (f"<p><b>World:</b> the built-in {esc(d.world)} world{profile}"
             f" (docs/data.md).</p>" if ds.root is None else "")
    lines = [world + f"<p><b>Dataset:</b> {esc(ds.describe())}. Split ({esc(how)}): "
             f"{len(s.train)} training, {len(s.val)} selection and {len(s.test)} reported "
             f"session parts"
             + (" (selection and report use the same held-out sessions)" if s.val_is_test
                else "; model selection never saw the reported part")
             + f". Selection sessions: {esc(', '.join(parts['val']))}. "
             f"Reported sessions: {esc(', '.join(parts['test']))}. "
             f"<b>Weights:</b> {esc(origin)}.</p>"]
    lines += [f"<p><b>Warning:</b> {esc(w)}</p>" for w in rt.warnings]
    return "".join(lines)
