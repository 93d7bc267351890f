"""Estimators by name: build, list, and load shipped or trained weights."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..errors import XhapError


@dataclass(frozen=True)
class Spec:
    name: str
    kind: str                      # "learned" | "fitted" | "fixed"
    description: str
    make: Callable | None = None   # window -> (core nn.Module, config dataclass)


def _xhap(window: int):
    from .xhap_model import XHap, XHapConfig

    c = XHapConfig()
    return XHap(c), c


def _tcn(window: int):
    from .tcn import TCN, TCNConfig, layers_for

    c = TCNConfig(layers=layers_for(window))
    return TCN(c), c


def _clt(window: int):
    from .convlstmtran import ConvLSTMTran, ConvLSTMTranConfig

    c = ConvLSTMTranConfig(max_len=max(64, window))
    return ConvLSTMTran(c), c


SPECS = {
    "xhap": Spec("xhap", "learned", "two GRU encoders + 8-head cross-attention (the paper's)",
                 _xhap),
    "tcn": Spec("tcn", "learned", "dilated causal TCN with operator conditioning "
                "(Borovykh 2018)", _tcn),
    "convlstmtran": Spec("convlstmtran", "learned", "conv -> LSTM -> Transformer "
                         "(Kokkinis 2025)", _clt),
    "zoh": Spec("zoh", "fixed", "zero-order hold (IEEE 1918.1.1 receiver)"),
    "linear": Spec("linear", "fixed", "linear extrapolation of the last two forces"),
    "ridge": Spec("ridge", "fitted", "ridge regression on the window"),
}
LEARNED = tuple(n for n, s in SPECS.items() if s.kind == "learned")
CLASSICAL = tuple(n for n, s in SPECS.items() if s.kind != "learned")
WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"


def spec(name: str) -> Spec:
    if name not in SPECS:
        raise XhapError(f"unknown model {name!r} (known: {', '.join(SPECS)})")
    return SPECS[name]


def build_module(name: str, window: int):
    """A fresh :class:`Normalized` module for a learned estimator, and its config dataclass."""
    from .base import Normalized

    s = spec(name)
    if s.make is None:
        raise XhapError(f"model {name!r} has no trainable network")
    core, c = s.make(window)
    return Normalized(core), c


def list_models(window: int = 20) -> list[dict]:
    out = []
    for name, s in SPECS.items():
        if s.kind == "learned":
            params = build_module(name, window)[0].num_params()
        elif name == "ridge":
            params = (window * 9 + 3) * 3 + 3     # W over L*3 + 3 + L*6 features, and b
        else:
            params = 0
        out.append({"name": name, "params": params, "kind": s.kind,
                    "description": s.description})
    return out


def config_dict(c) -> dict:
    return dataclasses.asdict(c)
