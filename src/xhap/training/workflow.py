"""Train or fit estimators on a dataset into one weights folder that every command reads.

Layout of a weights folder DIR (the one ``--weights-dir`` reads)::

    DIR/NAME.safetensors + DIR/NAME.json    the model to use (a learned model's best epoch)
    DIR/NAME/                               a learned model's checkpoints (last, best, resume)

Every manifest records the dataset (name, fingerprint) and the sessions of each split.
"""

from __future__ import annotations

from pathlib import Path

from ..config import Config
from ..errors import XhapError


def provenance(ds) -> dict:
    ix = ds.index()
    return {"dataset": ds.fingerprint, "dataset_name": ds.name,
            "dataset_root": None if ds.root is None else str(ds.root),
            "splits": ix["splits"], "split_by": ix["split_by"]}


def trainable(names=None) -> tuple[str, ...]:
    """Every learned and fitted estimator (or the given ones, checked)."""
    from ..estimators import get, resolve

    chosen = resolve(names) if names else None
    pool = chosen or resolve(None)
    out = tuple(n for n in pool if get(n).kind != "fixed")
    if chosen:
        fixed = [n for n in chosen if get(n).kind == "fixed"]
        if fixed:
            raise XhapError(f"model {fixed[0]!r} has nothing to train")
    return out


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
