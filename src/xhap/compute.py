"""Where torch work runs: the device and the CPU threads, chosen once per process.

``[compute] device`` (``--device`` on train / evaluate / reproduce) is ``auto`` (CUDA when torch
sees a CUDA device, else Apple's MPS when available, else the CPU), or ``cpu``, ``cuda``
(``cuda:N``) or ``mps``. ``threads`` is torch's intra-op thread count (0: torch's default, one per
core). :func:`use` applies both; the CLI calls it once at the start of a command, so no
module sets threads of its own on the accuracy path (the single-thread latency probe restores
them afterwards).

Only inference and training tensors move to the device; every metric is computed in numpy on
the CPU. On the CPU the results are bit-identical to a run without this module. The CUDA and MPS
paths are exercised by the selection logic's tests only: no accelerator was available where
this was written (docs/benchmarks.md).
"""

from __future__ import annotations

from .errors import XhapError

DEVICES = ("auto", "cpu", "cuda", "mps")

_state: dict = {"name": "auto", "device": None}


def resolve(name: str = "auto", cuda_available=None, mps_available=None) -> str:
    """The torch device string for ``name``: ``auto`` -> ``cuda`` if available, else ``mps``
    if available, else ``cpu``; an explicit accelerator that torch cannot see is an error
    (one line), never a silent fall-back to the CPU. The ``*_available`` arguments default to
    torch's own answers (tests pass booleans)."""
    import torch

    cuda = torch.cuda.is_available() if cuda_available is None else cuda_available
    if mps_available is None:
        mps = bool(getattr(torch.backends, "mps", None) and torch.backends.mps.is_available())
    else:
        mps = mps_available
    base = name.split(":", 1)[0]
    if base not in DEVICES or (name != base and base != "cuda"):
        raise XhapError(f"unknown device {name!r}: expected one of {', '.join(DEVICES)} "
                        f"(or cuda:N)")
    if base == "auto":
        return "cuda" if cuda else "mps" if mps else "cpu"
    if base == "cuda" and not cuda:
        raise XhapError(f"device {name!r}: torch sees no CUDA device (this torch is "
                        f"{torch.__version__}; README, 'On a GPU': installing a CUDA wheel)")
    if base == "mps" and not mps:
        raise XhapError("device 'mps': torch sees no Apple MPS device")
    return name


def use(device: str = "auto", threads: int = 0) -> None:
    """Choose this process's device and torch's CPU threads (0: torch's default, every core).
    An explicit device is checked here (one error line before any work); ``auto`` is resolved
    at the first torch call, so commands that never touch torch never import it."""
    _state.update(name=device, device=None if device == "auto" else resolve(device))
    if threads:
        import torch

        torch.set_num_threads(threads)


def device() -> str:
    """The device chosen by :func:`use` (``auto`` until then), resolved once."""
    if _state["device"] is None:
        _state["device"] = resolve(_state["name"])
    return _state["device"]
