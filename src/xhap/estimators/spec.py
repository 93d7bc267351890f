"""What every estimator is (:class:`Estimator`) and what the registry knows of it (:class:`Spec`).

An estimator maps ``(force [B, L, 3], operator [B, L, 6]) -> force at t [B, 3]`` in newtons and
SI units. Its ``window`` is the L it was trained or fitted with (from its weights manifest), or
``None`` when it works with any L (the fixed receivers). Three kinds of :class:`Spec` build and
load them:

* :class:`FixedSpec`: no parameters (zero-order hold, linear extrapolation);
* :class:`FittedSpec`: fitted in closed form on the training windows (ridge, kalman); the
  class is a :class:`~xhap.estimators.receiver.FittedReceiver` (hyperparameters as keywords,
  ``fit(split)``, ``state()``, ``load_state(tensors)``, ``hyper()``, ``count(window)``, a
  ``from_manifest`` classmethod); ``config_keys`` maps a hyperparameter to its ``[train]`` key;
* :class:`LearnedSpec`: a ``torch.nn.Module`` core trained by :mod:`xhap.training`, wrapped in
  :class:`~xhap.estimators.base.Normalized` and served by
  :class:`~xhap.estimators.base.TorchEstimator`.

Weights are ``NAME.safetensors`` with a ``NAME.json`` manifest (model, window, ...) beside them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import XhapError
from . import weights as W
from .receiver import KINDS  # noqa: F401  (re-exported: the registry checks against it)

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"   # WORLD/NAME.safetensors
DEFAULT_WORLD = "virtual"       # the built-in world whose shipped weights load by default


def shipped_path(name: str, world: str | None = None) -> Path:
    """The shipped weights of ``name`` trained on the built-in ``world``."""
    return WEIGHTS_DIR / (world or DEFAULT_WORLD) / f"{name}.safetensors"


@runtime_checkable
class Estimator(Protocol):
    """The one interface: learned, fitted, fixed, and every inference backend."""

    name: str
    window: int | None        # L of the weights; None: any window
    manifest: dict            # the weights manifest ({} for fixed receivers)

    def predict(self, force: np.ndarray, operator: np.ndarray) -> np.ndarray:
        """force [B, L, 3] (t-L .. t-1), operator [B, L, 6] (t-L+1 .. t) -> [B, 3] (N)."""
        ...

    def num_params(self) -> int:
        ...


def window_of(est: Estimator, default: int) -> int:
    """The window ``est`` must be fed: its own, or ``default`` when it takes any."""
    own = getattr(est, "window", None)
    return int(own) if own else int(default)


def require_window(est: Estimator, L: int) -> int:
    """``L`` if ``est`` can run with windows of ``L``; one clear error if its weights were
    trained with another (never a silent mix)."""
    own = getattr(est, "window", None)
    if own and int(own) != int(L):
        raise XhapError(f"model {getattr(est, 'name', '?')!r} was trained with window {own}, "
                        f"asked to run with {L}")
    return int(L)


@dataclass(frozen=True)
class Spec:
    """What the registry knows of one receiver. The kind is the spec's class (and the
    receiver class's ``kind``, which :func:`~xhap.estimators.registry.register` checks)."""

    kind: ClassVar[str] = ""
    name: str
    description: str
    backends: tuple[str, ...]          # inference backends, preferred first

    @property
    def receiver_class(self):
        """The class it builds (its ``kind`` must be this spec's), or None."""
        return None

    def default_path(self, world: str | None = None) -> Path:
        return shipped_path(self.name, world)

    @property
    def has_weights(self) -> bool:
        return self.kind != "fixed"

    def build(self, window: int, train_cfg=None) -> Estimator:
        """A fresh estimator (untrained, unfitted, or simply the fixed receiver)."""
        raise NotImplementedError

    def load(self, path: str | Path | None = None, world: str | None = None) -> Estimator:
        """The estimator from weights at ``path`` (default: the ones shipped for the built-in
        ``world``, default :data:`DEFAULT_WORLD`)."""
        raise NotImplementedError

    def save(self, est: Estimator, path: str | Path, manifest: dict) -> Path:
        raise XhapError(f"model {self.name!r} has no weights to save")

    def num_params(self, window: int) -> int:
        return 0

    def _read(self, path, world=None) -> tuple[dict, dict, Path]:
        p = Path(path) if path else self.default_path(world)
        tensors, manifest = W.read(p)
        if manifest.get("model") != self.name:
            raise XhapError(f"{p}: checkpoint is of model {manifest.get('model')!r}, "
                            f"not {self.name!r}")
        window = manifest.get("window")
        if isinstance(window, bool) or not isinstance(window, int) or window <= 0:
            raise XhapError(f"{p}: manifest has no valid window length")
        return tensors, manifest, p


@dataclass(frozen=True)
class FixedSpec(Spec):
    kind: ClassVar[str] = "fixed"
    factory: Callable[[], Estimator] = None

    @property
    def receiver_class(self):
        return self.factory if isinstance(self.factory, type) else None

    def build(self, window: int = 0, train_cfg=None) -> Estimator:
        return self.factory()

    def load(self, path=None, world=None) -> Estimator:
        return self.factory()


@dataclass(frozen=True)
class FittedSpec(Spec):
    kind: ClassVar[str] = "fitted"
    cls: Any = None
    # hyperparameter -> the [train] key that sets it (the receiver class reads no config)
    config_keys: dict = dataclasses.field(default_factory=dict)

    @property
    def receiver_class(self):
        return self.cls

    def build(self, window: int, train_cfg=None) -> Estimator:
        hyper = {k: getattr(train_cfg, key) for k, key in self.config_keys.items()
                 if train_cfg is not None}
        return self.cls(window=window, **hyper)

    def load(self, path=None, world=None) -> Estimator:
        tensors, manifest, p = self._read(path, world)
        est = self.cls.from_manifest(manifest)
        try:
            est.load_state({k: v.numpy() for k, v in tensors.items()})
        except KeyError as exc:
            raise XhapError(f"{p}: {self.name} weights lack tensor {exc}") from None
        est.manifest = manifest
        return est

    def save(self, est, path, manifest: dict) -> Path:
        return W.save(path, est.state(), {**manifest, "model": self.name, "window": est.window,
                                          **est.hyper()})

    def num_params(self, window: int) -> int:
        return self.cls.count(window)


@dataclass(frozen=True)
class LearnedSpec(Spec):
    kind: ClassVar[str] = "learned"
    core: Any = None                               # nn.Module class, built from its config
    config_for: Callable[[int], Any] = None        # window -> architecture config dataclass

    def module(self, window: int, output: str = "absolute", base: str | None = None):
        """A fresh :class:`Normalized` module for ``window`` (``output``: what the core
        predicts, :data:`~xhap.config.OUTPUTS`; ``base``: what a delta is added to,
        :data:`~xhap.config.BASES`, default zoh for a delta) and its architecture config."""
        from .base import Normalized

        c = self.config_for(window)
        return Normalized(self.core(c), output=output, base=base, window=window), c

    def build(self, window: int, train_cfg=None) -> Estimator:
        from .base import TorchEstimator

        output = getattr(train_cfg, "output", "absolute")
        base = getattr(train_cfg, "base", None)
        base = None if base == "auto" else base
        return TorchEstimator(self.name, self.module(window, output, base)[0], window,
                              factory=self._factory(window, output, base))

    def _factory(self, window: int, output: str, base: str | None):
        """A fresh module of the same hyperparameters (:meth:`TorchEstimator.clone`)."""
        return lambda: self.module(window, output, base)[0]

    @property
    def receiver_class(self):
        from .base import TorchEstimator

        return TorchEstimator

    def load(self, path=None, world=None) -> Estimator:
        from ..config import BASES, OUTPUTS
        from .base import TorchEstimator

        tensors, manifest, p = self._read(path, world)
        output = manifest.get("output", "absolute")      # weights from before the option
        if output not in OUTPUTS:
            raise XhapError(f"{p}: manifest output {output!r} is not one of {OUTPUTS}")
        base = manifest.get("base")                       # before the option: by output
        if base is not None and (base not in BASES[1:] or
                                 (base == "none") != (output == "absolute")):
            raise XhapError(f"{p}: manifest base {base!r} does not fit output {output!r}")
        module, _ = self.module(int(manifest["window"]), output, base)
        W.load_state(module, tensors, p)
        est = TorchEstimator(self.name, module.eval(), int(manifest["window"]),
                             factory=self._factory(int(manifest["window"]), output, base))
        est.manifest = manifest
        return est

    def save(self, est, path, manifest: dict) -> Path:
        """``est``: a :class:`TorchEstimator` (or its :class:`Normalized` module, with
        ``manifest["window"]``)."""
        module = getattr(est, "module", est)
        window = int(getattr(est, "window", None) or manifest["window"])
        c = self.config_for(window)
        return W.save(path, module.state_dict(), {**manifest, "model": self.name,
                                                  "window": window, "output": module.output,
                                                  "base": module.base,
                                                  "config": dataclasses.asdict(c)})

    def num_params(self, window: int) -> int:
        return self.module(window)[0].num_params()
