"""Named components: one registry per kind (SNR process, FEC model, loss model, ...).

A component is a class registered under its name with a decorator, in the file that defines
it; a config key names it, and the registry is the one place that says "unknown"::

    FECS = Registry("FEC model", "link.fec.model")

    @FECS.register("heuristic")
    class HeuristicFec: ...

    FECS.get(cfg.link.fec.model)      # the class; ConfigError naming the key when unknown
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from . import plugins
from .errors import ConfigError, warn

T = TypeVar("T")


class Registry(Generic[T]):
    """Classes of one kind by name, in registration order; with an entry-point ``group``
    (:mod:`xhap.plugins`), the installed packages' components of that kind join the first
    time a name is looked up."""

    def __init__(self, kind: str, key: str, group: str | None = None):
        self.kind, self.key, self.group = kind, key, group   # "FEC model", its config key
        self._own: dict[str, T] = {}
        self._plugged = group is None

    @property
    def _items(self) -> dict[str, T]:
        if not self._plugged:
            self._plugged = True
            for name, cls in plugins.load(self.group):
                if self._own.get(name) is cls:          # it registered itself on import
                    continue
                if name in self._own or not isinstance(cls, type):
                    warn(f"plugin {self.kind} {name!r} ({self.group}): "
                         + ("takes a name already registered" if name in self._own
                            else f"{cls!r} is not a class") + "; left out")
                    continue
                cls.name = name
                self._own[name] = cls
        return self._own

    def register(self, name: str) -> Callable[[T], T]:
        """Class decorator: ``@REG.register("name")``; sets ``cls.name``. A name registered
        twice is a programming error (ValueError), not a user's."""
        def add(cls: T) -> T:
            if name in self._own:
                raise ValueError(f"{self.kind} {name!r} is registered twice")
            cls.name = name
            self._own[name] = cls
            return cls
        return add

    def unregister(self, name: str) -> None:
        """Remove a component (for tests that register a toy one)."""
        self._own.pop(name, None)

    def get(self, name: str) -> T:
        if name not in self._items:
            raise ConfigError(self.key, f"must be one of {', '.join(self._items)}, got "
                                        f"{name!r}")
        return self._items[name]

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items
