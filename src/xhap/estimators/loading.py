"""Load an estimator by name from shipped weights (``xhap/weights``) or a given file."""

from __future__ import annotations

from pathlib import Path

from ..errors import XhapError
from . import weights as W
from .base import Estimator, TorchEstimator
from .classical import LinearExtrapolation, Ridge, ZeroOrderHold
from .registry import WEIGHTS_DIR, build_module, config_dict, spec


def save_learned(path, name: str, module, window: int, manifest: dict) -> Path:
    _, c = build_module(name, window)
    return W.save(path, module.state_dict(), {"model": name, "window": window,
                                              "config": config_dict(c), **manifest})


def save_ridge(path, est: Ridge, manifest: dict) -> Path:
    return W.save(path, est.state(), {"model": "ridge", "window": est.window,
                                      "alpha": est.alpha, **manifest})


def load_learned(name: str, path: str | Path):
    """(Normalized module, manifest) from ``path``; checks the model name and every shape."""
    tensors, manifest = W.read(path)
    if manifest.get("model") != name:
        raise XhapError(f"{path}: checkpoint is of model {manifest.get('model')!r}, not {name!r}")
    window = int(manifest.get("window", 0))
    if window <= 0:
        raise XhapError(f"{path}: manifest has no valid window length")
    module, _ = build_module(name, window)
    W.load_state(module, tensors, path)
    return module.eval(), manifest


def default_path(name: str) -> Path:
    return WEIGHTS_DIR / f"{name}.safetensors"


def load(name: str, path: str | Path | None = None, window: int | None = None) -> Estimator:
    """An estimator ready to predict. Learned and ridge models read weights from ``path`` (or
    the shipped ones); zoh and linear need none."""
    s = spec(name)
    if name == "zoh":
        return ZeroOrderHold()
    if name == "linear":
        return LinearExtrapolation()
    p = Path(path) if path else default_path(name)
    if name == "ridge":
        tensors, manifest = W.read(p)
        if manifest.get("model") != "ridge":
            raise XhapError(f"{p}: checkpoint is of model {manifest.get('model')!r}, not 'ridge'")
        est = Ridge(int(manifest["window"]), float(manifest.get("alpha", 1.0)))
        try:
            est.load_state({k: v.numpy() for k, v in tensors.items()})
        except KeyError as exc:
            raise XhapError(f"{p}: ridge weights lack tensor {exc}") from None
        est.manifest = manifest
        return est
    assert s.kind == "learned"
    module, manifest = load_learned(name, p)
    est = TorchEstimator(name, module, int(manifest["window"]))
    est.manifest = manifest
    return est
