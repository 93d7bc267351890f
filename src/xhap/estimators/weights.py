"""Weights as safetensors with a JSON manifest beside them; never pickle.

``NAME.safetensors`` holds the tensors; ``NAME.json`` the manifest: model name, architecture
config, window, dataset fingerprint, epoch, metrics, recipe. Loading checks that the manifest
names the model asked for and that every tensor has the expected shape.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from ..errors import XhapError
from ..io import atomic_path, write_json

FORMAT = 1
# a fitted parameter beyond this magnitude is refused like a NaN: no receiver of forces of a
# few newtons needs it, and products of such values overflow float32 in the 1 kHz loop
MAX_PARAMETER = 1e15


def check_finite(tensors: dict, path, max_abs: float = MAX_PARAMETER,
                 then: str = "nothing written") -> None:
    """Refuse parameters that are not finite or beyond ``max_abs`` (a diverged fit, or data out
    of range), naming the first such tensor; ``then`` ends the message (what was not done)."""
    for k, v in tensors.items():
        a = v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)
        if a.dtype.kind != "f" or a.size == 0:
            continue
        a = a.astype(np.float64, copy=False)
        ok = np.abs(a) <= max_abs                    # NaN compares false
        if not ok.all():
            bad = float(a.reshape(-1)[int(np.flatnonzero(~ok.reshape(-1))[0])])
            raise XhapError(f"{path}: parameter {k!r} holds {bad:g} (not finite, or beyond "
                            f"{max_abs:g}): the fit diverged or its data is out of range; "
                            f"{then}")


def manifest_path(path: str | Path) -> Path:
    return Path(path).with_suffix(".json")


def save(path: str | Path, tensors: dict[str, torch.Tensor | np.ndarray], manifest: dict,
         max_abs: float = MAX_PARAMETER) -> Path:
    """Write ``tensors`` and the manifest; refused (nothing written) when a value is not finite
    or beyond ``max_abs`` (an optimiser's moments pass ``inf``: only finiteness applies)."""
    from safetensors.torch import save_file

    path = Path(path)
    check_finite(tensors, path, max_abs)
    t = {k: (torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else
             v.detach().contiguous().cpu()) for k, v in tensors.items()}
    with atomic_path(path, suffix=".safetensors") as tmp:
        save_file(t, str(tmp))
        digest = hashlib.sha256(Path(tmp).read_bytes()).hexdigest()
    # the manifest names its tensors' hash: a write interrupted between the two files (new
    # tensors, old manifest) is caught by read(), never loaded as a consistent pair
    write_json(manifest_path(path), {"format": FORMAT, **manifest, "sha256": digest})
    return path


def saved_sha256(path: str | Path) -> str:
    """The sha256 that :func:`save` wrote into ``path``'s manifest (no tensors read)."""
    return json.loads(manifest_path(path).read_text())["sha256"]


def read(path: str | Path, max_abs: float = MAX_PARAMETER) -> tuple[dict[str, torch.Tensor],
                                                                      dict]:
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    path = Path(path)
    mpath = manifest_path(path)
    if not path.exists():
        raise XhapError(f"{path}: weights file not found")
    if not mpath.exists():
        raise XhapError(f"{mpath}: manifest not found beside the weights")
    try:
        manifest = json.loads(mpath.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise XhapError(f"{mpath}: corrupt manifest: {exc}") from None
    want = manifest.get("sha256") if isinstance(manifest, dict) else None
    if want is not None and hashlib.sha256(path.read_bytes()).hexdigest() != want:
        raise XhapError(f"{path}: corrupt or replaced weights file: its sha256 does not match "
                        f"the manifest {mpath.name} (a write interrupted between the two?)")
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise XhapError(f"{path}: corrupt weights file: {exc}") from None
    check_finite(tensors, path, max_abs, then="refusing to load it")
    return tensors, manifest


def load_state(module: torch.nn.Module, tensors: dict[str, torch.Tensor], path) -> None:
    own = module.state_dict()
    missing = sorted(set(own) - set(tensors))
    extra = sorted(set(tensors) - set(own))
    if missing or extra:
        raise XhapError(f"{path}: weights do not fit this model (missing {missing[:3]}, "
                        f"unexpected {extra[:3]})")
    for k, v in own.items():
        if tuple(tensors[k].shape) != tuple(v.shape):
            raise XhapError(f"{path}: tensor {k!r} has shape {tuple(tensors[k].shape)}, the "
                            f"model expects {tuple(v.shape)}")
    module.load_state_dict(tensors)
