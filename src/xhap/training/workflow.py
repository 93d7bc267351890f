"""Train or fit estimators on a dataset into one weights folder that every command reads.

Layout of a weights folder DIR (the one ``--weights-dir`` reads)::

    DIR/NAME.safetensors + DIR/NAME.json    the model to use (a learned model's best epoch)
    DIR/NAME/                               a learned model's checkpoints (last, best, resume)

Every manifest records the dataset (name, fingerprint) and the sessions of each split.
"""

from __future__ import annotations

from pathlib import Path

from ..config import Config
from ..datasets.provenance import provenance
from ..errors import XhapError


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


def train_into(name: str, ds, cfg: Config, out: str | Path, epochs: int | None = None,
               resume: bool = False, progress: bool = True, tensorboard: bool = False) -> Path:
    """Train (learned) or fit (fitted) ``name`` on ``ds.split``; returns DIR/NAME.safetensors."""
    from ..estimators import get
    from ..evaluation import VAL_STRIDE, evaluate, windows_of
    from .train import fit, train

    spec = get(name)
    out = Path(out)
    prov = provenance(ds)
    target = out / f"{name}.safetensors"
    val = windows_of(ds.split.val, cfg.data.window, stride=VAL_STRIDE)
    if spec.kind == "fitted":
        est = fit(name, ds.split, cfg)
        return spec.save(est, target, {**prov, "seed": cfg.seed, "val_stride": VAL_STRIDE,
                                       "metrics": evaluate(est, val)})
    if spec.kind != "learned":
        raise XhapError(f"model {name!r} has nothing to train")
    r = train(name, ds.split, cfg, out / name, epochs=epochs, resume=resume, progress=progress,
              tensorboard=tensorboard, provenance=prov)
    est = spec.load(out / name / "best.safetensors")
    man = {k: v for k, v in est.manifest.items() if k not in ("format",)}
    man.update({"val_stride": VAL_STRIDE, "metrics": evaluate(est, val),
                "history": r.history, "train_seconds": r.seconds})
    return spec.save(est, target, man)


def train_task(config_json: str, name: str, out: str, epochs: int | None,
               resume: bool) -> str:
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
    return str(train_into(name, ds, cfg, out, epochs=epochs, resume=resume, progress=False))


def train_all(names, cfg: Config, out: str | Path, epochs: int | None = None,
              resume: bool = False, workers: int = 1, scheduler: str | None = None) -> list[str]:
    """Train or fit ``names`` through :class:`xhap.executor.Executor`: in this process
    (``workers = 1``, no scheduler), in a local pool, or on a Dask cluster; each model's
    draws come from its own seed streams, so every placement trains the same weights. With
    several local workers and ``train.threads = 0`` each gets its share of the cores."""
    import json
    import os

    from ..config import to_dict
    from ..executor import Executor

    ex = Executor(workers, scheduler)
    if ex.parallel and not scheduler and cfg.train.threads == 0:
        cfg = cfg.replace(**{"train.threads": max(1, (os.cpu_count() or 1) // ex.workers)})
    spec = json.dumps(to_dict(cfg))
    try:
        return ex.starmap(train_task, [(spec, n, str(out), epochs, resume) for n in names],
                          progress="training" if ex.parallel else None)
    finally:
        ex.close()
