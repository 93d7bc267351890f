"""Every estimator by name. Adding one is a new file with its :class:`Spec` plus one line here.

    from xhap.estimators.registry import get, names
    est = get("xhap").load()            # shipped weights
    get("ridge").num_params(20)
"""

from __future__ import annotations

from collections.abc import Iterable

from ..errors import XhapError
from . import classical, convlstmtran, kalman, tcn, xhap_model
from .spec import DEFAULT_WORLD, KINDS, WEIGHTS_DIR, Spec, shipped_path

REGISTRY: dict[str, Spec] = {}


def register(spec: Spec) -> Spec:
    """Add a receiver. Its kind is the spec's class; a receiver class that declares another
    (``Receiver.kind``) is a programming error, refused here."""
    if spec.kind not in KINDS:
        raise ValueError(f"{spec.name}: kind must be one of {KINDS}")
    own = getattr(spec.receiver_class, "kind", spec.kind)
    if own != spec.kind:
        raise ValueError(f"{spec.name}: a {type(spec).__name__} builds {own} receivers "
                         f"({spec.receiver_class.__name__}.kind), not {spec.kind}")
    if spec.name in REGISTRY:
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
