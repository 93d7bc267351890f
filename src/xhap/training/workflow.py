"""Train or fit estimators on a dataset into one weights folder that every command reads.

Layout of a weights folder DIR (the one ``--weights-dir`` reads)::

    DIR/NAME.safetensors + DIR/NAME.json    the model to use (a learned model's best epoch)
    DIR/NAME/                               a learned model's checkpoints (last, best, resume)
    DIR/NAME.partial/                       a training in progress, or interrupted (--resume)

Every manifest records the dataset (name, fingerprint) and the sessions of each split.
A model trained before is replaced only with ``force``; a training fills ``NAME.partial`` and,
complete, publishes ``NAME.safetensors`` (its manifest last) and renames ``NAME.partial`` onto
``NAME``: an interrupted training leaves the earlier model and its checkpoints as they were.
"""

from __future__ import annotations

from pathlib import Path

from ..config import Config
from ..datasets.provenance import provenance
from ..errors import XhapError
from ..estimators.spec import window_of
from ..evaluation import choose_handover
from ..handover import FILE
from ..io import write_json


def trainable(names=None) -> tuple[str, ...]:
    """The given models (checked: each must be learned or fitted), or every learned and
    fitted one."""
    from ..estimators import get, resolve

    if not names:
        return tuple(n for n in resolve(None) if get(n).kind != "fixed")
    chosen = resolve(names)
    for n in chosen:
        if get(n).kind == "fixed":
            raise XhapError(f"model {n!r} has nothing to train")
    return chosen


def check_out(out: str | Path, names, force: bool = False, resume: bool = False) -> Path:
    """``out`` may receive ``names``: a model trained there before is replaced only with
    ``force``, an interrupted training is continued with ``resume`` or discarded with ``force``;
    ``resume`` needs a checkpoint. Called for every model before any is trained."""
    from ..estimators import get

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise XhapError(f"--out {out} exists and is not a folder")
    for n in names:
        learned = get(n).kind == "learned"
        work, done = out / f"{n}.partial", out / n
        # a training stopped before its first checkpoint left nothing to continue: both
        # messages below say so (the folder is discarded by the next run without --resume)
        bare = learned and work.exists() and not (work / "last.safetensors").is_file()
        if resume:                  # a fitted model is fitted again (the same result)
            if learned and not ((work / "last.safetensors").is_file()
                                or (done / "last.safetensors").is_file()):
                why = (f"{n}.partial/ holds no checkpoint (stopped before its first epoch "
                       f"ended); run without --resume to start over") if bare else \
                    f"no {n}.partial/ or {n}/ with last.safetensors"
                raise XhapError(f"{out}: nothing to resume for {n}: {why}")
            continue
        if force:
            continue
        if learned and work.exists() and not bare:
            raise XhapError(f"{work}: an interrupted training of {n} is there (--resume "
                            f"continues it, --force starts over)")
        if (out / f"{n}.safetensors").exists() or (learned and done.exists()):
            raise XhapError(f"--out {out} already holds a trained {n} (--force replaces it"
                            f"{', --resume continues its training' if learned else ''}; or "
                            f"choose another --out)")
    return out


def train_into(name: str, ds, cfg: Config, out: str | Path, epochs: int | None = None,
               resume: bool = False, progress: bool = True, tensorboard: bool = False,
               force: bool = False) -> Path:
    """Train (learned) or fit (fitted) ``name`` on ``ds.split``; returns DIR/NAME.safetensors.
    Refuses (before any work) to replace a model trained before unless ``force``."""
    from ..estimators import get
    from ..outputs import lock

    spec = get(name)
    if spec.kind not in ("fitted", "learned"):
        raise XhapError(f"model {name!r} has nothing to train")
    out = check_out(out, [name], force, resume)
    out.mkdir(parents=True, exist_ok=True)
    held = lock(out / name, "--out")          # one training of NAME in DIR at a time
    try:
        return _train_locked(spec, ds, cfg, out, epochs, resume, progress, tensorboard)
    finally:
        held.unlink(missing_ok=True)


def _train_locked(spec, ds, cfg: Config, out: Path, epochs, resume: bool, progress: bool,
                  tensorboard: bool) -> Path:
    import shutil

    from ..evaluation import VAL_STRIDE, evaluate, windows_of
    from ..outputs import replace_folder
    from .fit import fit
    from .train import train

    name = spec.name
    prov = provenance(ds)
    target = out / f"{name}.safetensors"
    val = windows_of(ds.split.val, cfg.data.window, stride=VAL_STRIDE)
    if spec.kind == "fitted":
        est = fit(name, ds.split, cfg)
        return spec.save(est, target, {**prov, "seed": cfg.seed, "val_stride": VAL_STRIDE,
                                       "metrics": evaluate(est, val),
                                       "handover": handover_record(est, ds, cfg)})
    work, done = out / f"{name}.partial", out / name
    if not (resume and (work / "last.safetensors").is_file()):
        shutil.rmtree(work, ignore_errors=True)       # checked: --force, or nothing there
        if resume:                                    # more epochs of an ended training:
            shutil.copytree(done, work)               # the ended one stays until this ends
    r = train(name, ds.split, cfg, work, epochs=epochs, resume=resume, progress=progress,
              tensorboard=tensorboard, provenance=prov)
    est = spec.load(work / "best.safetensors")
    man = {k: v for k, v in est.manifest.items() if k not in ("format",)}
    man.update({"val_stride": VAL_STRIDE, "metrics": evaluate(est, val),
                "history": r.history, "train_seconds": r.seconds,
                "handover": handover_record(est, ds, cfg)})
    path = spec.save(est, target, man)                # the model first, then its checkpoints
    replace_folder(work, done)
    return path


def handover_record(est, ds, cfg: Config) -> dict:
    """The hand-over in a burst chosen for ``est`` on ``ds``'s selection split
    (:func:`xhap.evaluation.choose_handover`), as its manifest records it."""
    _, rec = choose_handover(est, ds.split.val, window_of(est, cfg.data.window))
    return {**rec, "dataset": ds.fingerprint, "split": "val"}


def fixed_handovers(ds, cfg: Config, out: str | Path) -> Path:
    """``out/handover.json``: the hand-over chosen for each receiver without weights (they
    have no manifest) on ``ds``'s selection split, beside the trained ones."""
    from ..estimators import get, names

    table = {n: handover_record(get(n).load(), ds, cfg) for n in names("fixed")}
    path = Path(out) / FILE
    write_json(path, {"dataset": ds.fingerprint, "dataset_name": ds.name, "split": "val",
                      "receivers": table})
    return path


def train_task(config_json: str, name: str, out: str, epochs: int | None,
               resume: bool, force: bool = False) -> str:
    """One model of ``xhap train --all`` in an executor worker (top-level, so it pickles):
    the worker opens the dataset itself from the config (the built-in cache or
    ``data.source``, which a cluster's workers must see at the same path)."""
    import json

    from .. import compute
    from ..config import from_dict
    from ..datasets import open_dataset

    cfg = from_dict(json.loads(config_json))
    compute.use(cfg.compute.device, cfg.compute.threads)
    ds = open_dataset(cfg)
    return str(train_into(name, ds, cfg, out, epochs=epochs, resume=resume, progress=False,
                          force=force))


def train_all(names, cfg: Config, out: str | Path, epochs: int | None = None,
              resume: bool = False, workers: int = 1, scheduler: str | None = None,
              force: bool = False) -> list[str]:
    """Train or fit ``names`` through :class:`xhap.executor.Executor`: in this process
    (``workers = 1``, no scheduler), in a local pool, or on a Dask cluster; each model's
    draws come from its own seed streams, so every placement trains the same weights. With
    several local workers and ``train.threads = 0`` each gets its share of the cores."""
    import json
    import os

    from ..config import to_dict
    from ..executor import Executor

    check_out(out, names, force, resume)             # every model checked before any work
    ex = Executor(workers, scheduler)
    if ex.parallel and not scheduler and cfg.train.threads == 0:
        cfg = cfg.replace(**{"train.threads": max(1, (os.cpu_count() or 1) // ex.workers)})
    spec = json.dumps(to_dict(cfg))
    try:
        return ex.starmap(train_task, [(spec, n, str(out), epochs, resume, force) for n in names],
                          progress="training" if ex.parallel else None)
    finally:
        ex.close()
