"""Every estimator by name. Adding one is a new file with its :class:`Spec` plus one line here,
or, from another package, an entry point of the group ``xhap.receivers`` (:mod:`xhap.plugins`).

    from xhap.estimators.registry import get, names
    est = get("xhap").load()            # shipped weights
    get("ridge").num_params(20)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from .. import plugins
from ..errors import XhapError, warn
from . import classical, convlstmtran, kalman, tcn, xhap_model
from .receiver import Receiver
from .spec import DEFAULT_WORLD, KINDS, WEIGHTS_DIR, FittedSpec, FixedSpec, Spec, shipped_path


class _Registry(dict):
    """The specs by name; the installed packages' receivers (entry points of the group
    ``xhap.receivers``, :mod:`xhap.plugins`) join the first time it is read."""

    _plugged = False

    def _plug(self) -> None:
        if self._plugged:
            return
        self._plugged = True
        for name, obj in plugins.load("xhap.receivers"):
            try:
                spec = _spec_of(name, obj)
                if spec.name in self:
                    raise ValueError(f"the name {spec.name!r} is taken")
                register(spec)
            except (TypeError, ValueError) as exc:
                warn(f"plugin receiver {name!r} (xhap.receivers): {exc}; left out")

    def __getitem__(self, k):
        self._plug()
        return super().__getitem__(k)

    def __contains__(self, k):
        self._plug()
        return super().__contains__(k)

    def __iter__(self):
        self._plug()
        return super().__iter__()

    def __len__(self):
        self._plug()
        return super().__len__()

    def items(self):
        self._plug()
        return super().items()

    def keys(self):
        self._plug()
        return super().keys()

    def values(self):
        self._plug()
        return super().values()


def _spec_of(name: str, obj) -> Spec:
    """A plugin's entry point as a spec: a :class:`Spec` as it is, a fixed receiver class
    (:class:`~xhap.estimators.receiver.Receiver` with nothing to learn) as a
    :class:`FixedSpec` that builds it, a fitted one as a :class:`FittedSpec`."""
    if isinstance(obj, Spec):
        return obj if obj.name == name else dataclasses.replace(obj, name=name)
    if isinstance(obj, type) and issubclass(obj, Receiver):
        doc = (obj.__doc__ or obj.__name__).strip().splitlines()[0]
        if obj.kind == "fixed":
            return FixedSpec(name, doc, ("numpy",), factory=obj)
        if obj.kind == "fitted":
            return FittedSpec(name, doc, ("numpy",), cls=obj)
    raise TypeError(f"{obj!r} is neither a Spec nor a fixed or fitted Receiver subclass")


REGISTRY: dict[str, Spec] = _Registry()


def register(spec: Spec) -> Spec:
    """Add a receiver. Its kind is the spec's class; a receiver class that declares another
    (``Receiver.kind``) is a programming error, refused here."""
    if spec.kind not in KINDS:
        raise ValueError(f"{spec.name}: kind must be one of {KINDS}")
    own = getattr(spec.receiver_class, "kind", spec.kind)
    if own != spec.kind:
        raise ValueError(f"{spec.name}: a {type(spec).__name__} builds {own} receivers "
                         f"({spec.receiver_class.__name__}.kind), not {spec.kind}")
    if dict.__contains__(REGISTRY, spec.name):
        raise ValueError(f"estimator {spec.name!r} is registered twice")
    REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove an estimator (for tests that register a toy one)."""
    REGISTRY.pop(name, None)


register(xhap_model.SPEC)
register(tcn.SPEC)
register(convlstmtran.SPEC)
register(classical.ZOH)
register(classical.LINEAR)
register(classical.RIDGE)
register(kalman.SPEC)


def get(name: str) -> Spec:
    """The spec of ``name``; the one place that says "unknown model"."""
    if name not in REGISTRY:
        raise XhapError(f"unknown model {name!r} (known: {', '.join(REGISTRY)})")
    return REGISTRY[name]


def names(kind: str | None = None) -> tuple[str, ...]:
    return tuple(n for n, s in REGISTRY.items() if kind is None or s.kind == kind)


def resolve(requested: Iterable[str] | None, what: str = "models") -> tuple[str, ...]:
    """Validated names in the order given; empty or None means every registered estimator."""
    req = [n.strip() for n in (requested or ()) if n and n.strip()]
    if not req:
        return names()
    for n in req:
        if n not in REGISTRY:
            raise XhapError(f"{what}: unknown model {n!r} (known: {', '.join(REGISTRY)})")
    return tuple(dict.fromkeys(req))


def load(name: str, path=None, world: str | None = None):
    """An estimator ready to predict: weights from ``path``, or the ones shipped for the
    built-in ``world`` (default: the default world's)."""
    return get(name).load(path, world)


def list_models(window: int = 20) -> list[dict]:
    return [{"name": n, "params": s.num_params(window), "kind": s.kind,
             "backends": list(s.backends), "description": s.description}
            for n, s in REGISTRY.items()]


__all__ = ["REGISTRY", "register", "unregister", "get", "names", "resolve", "load",
           "list_models", "WEIGHTS_DIR", "DEFAULT_WORLD", "shipped_path"]
