"""Weights and the data they were trained on: where a weights folder's file for a model is,
and the warning when weights meet other data.

Every command that reads ``--weights-dir`` goes through :func:`weights_path` (or
:func:`load_for`), so a missing folder, a missing file and foreign weights are treated the same
everywhere: the folder must exist; a model without a file in it uses the shipped weights of
the world, with a warning; weights whose dataset fingerprint differs from the data's get a
warning naming both datasets. ``ds`` is any dataset (``name``, ``fingerprint``): this module
does not import :mod:`xhap.datasets`, which sits below the estimators.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import XhapError
from ..handover import attach, resolve
from .registry import get
from .spec import shipped_path


def foreign_weights(name: str, est, ds) -> str | None:
    """One warning line when ``est``'s weights were trained on other data than ``ds``'s split
    (their manifest's fingerprint differs); None when they match or it has no weights."""
    man = getattr(est, "manifest", None) or {}
    fp = man.get("dataset")
    if not fp or fp == ds.fingerprint:
        return None
    other = man.get("dataset_name") or "another dataset"
    return (f"{name} weights were trained on {other} (fingerprint {fp}), not on {ds.name} "
            f"(fingerprint {ds.fingerprint}): expect them to do worse here than on their own "
            f"data (retrain: xhap train --data ...)")


def weights_path(name: str, weights_dir: str | Path | None) -> tuple[Path | None, list[str]]:
    """(``weights_dir/NAME.safetensors``, or None for the shipped weights; the warnings).
    A ``weights_dir`` that does not exist is an error; a model without a file there (or
    without weights at all) uses the shipped ones."""
    if not weights_dir:
        return None, []
    if not Path(weights_dir).is_dir():
        raise XhapError(f"{weights_dir}: weights folder not found")
    if not get(name).has_weights:
        return None, []
    path = Path(weights_dir) / f"{name}.safetensors"
    if not path.exists():
        return None, [f"no {path}: {name} uses the shipped weights"]
    return path, []


def load_for(name: str, weights_dir=None, ds=None, world: str | None = None,
             handover: str = "auto", blend: int = 0):
    """(``name`` with weights from ``weights_dir`` or shipped for ``world``, the warnings to
    print: a missing file, or weights trained on other data than ``ds``). The estimator
    carries its hand-over in a burst (``restoration.handover``, ``handover_blend``:
    :func:`xhap.handover.resolve`; "auto" reads the choice recorded in its
    manifest, or for a receiver without weights in the folder's ``handover.json``)."""
    path, notes = weights_path(name, weights_dir)
    est = get(name).load(path, world)
    w = foreign_weights(name, est, ds) if ds is not None else None
    folder = Path(weights_dir) if weights_dir else shipped_path(name, world).parent
    ho, why = resolve(handover, blend, est, name, folder)
    attach(est, ho)
    return est, notes + ([w] if w else []) + ([why] if why else [])


def not_trained(name: str, weights_dir=None, world: str | None = None) -> str | None:
    """Why ``name`` cannot run (one line), or None: a receiver with weights that has neither a
    file in ``weights_dir`` nor shipped weights for ``world`` has not been trained. A new
    receiver is reported so, and left out, instead of failing a whole run."""
    spec = get(name)
    if not spec.has_weights:
        return None
    if weights_dir and (Path(weights_dir) / f"{name}.safetensors").exists():
        return None
    if shipped_path(name, world).exists():
        return None
    where = f"in {weights_dir} or " if weights_dir else ""
    return (f"{name}: not trained (no weights {where}shipped for the built-in "
            f"{world or 'default'} world): left out; xhap train --model {name} --out DIR, then "
            f"--weights-dir DIR")
