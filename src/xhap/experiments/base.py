"""The contract of an experiment: ``run(runtime, executor, done) -> Result``.

A :class:`Result` is a frozen dataclass that knows its JSON form (its key in results.json),
its CSV table, its figures and its report section. ``xhap reproduce`` is a loop over
:data:`xhap.experiments.EXPERIMENTS`; an experiment that builds on another names it in
``needs`` and finds its result in ``done``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

BASELINE = "baseline"          # the no-restoration row of every link experiment


@dataclass(frozen=True)
class Table:
    """A flat CSV table: ``name.csv`` with ``header`` and ``rows``."""

    name: str
    header: tuple[str, ...]
    rows: tuple[tuple, ...]


@dataclass(frozen=True)
class ReportContext:
    """What a report section needs besides its own result: the run's config and mode."""

    cfg: Any                      # xhap.config.Config
    quick: bool = False

    @property
    def headline_threshold(self) -> float:
        return self.cfg.experiments.headline_threshold


class Result(Protocol):
    key: ClassVar[str]            # its key in results.json
    title: ClassVar[str]          # its section title in the report

    def to_json(self) -> dict: ...

    def table(self) -> Table: ...

    def figures(self, out: Path) -> list[Path]: ...

    def section(self, ctx: ReportContext) -> str: ...


@dataclass(frozen=True)
class Experiment:
    """One experiment of the paper: its CLI name, its results.json key, what it needs."""

    name: str                                   # xhap experiment NAME
    key: str                                    # results.json key
    title: str                                  # progress line
    run: Callable[..., Result]                  # run(runtime, executor, done) -> Result
    needs: tuple[str, ...] = ()                 # keys of the experiments it builds on


def plan(experiments, wanted: set[str]) -> list[Experiment]:
    """The experiments of ``wanted`` (keys or CLI names) and what they need, in list order."""
    by_key = {e.key: e for e in experiments}
    by_name = {e.name: e.key for e in experiments}
    unknown = [w for w in wanted if w not in by_key and w not in by_name]
    if unknown:
        from ..errors import XhapError

        raise XhapError(f"unknown experiment {unknown[0]!r} (known: {', '.join(by_name)})")
    keys = {w if w in by_key else by_name[w] for w in wanted}
    grow = True
    while grow:
        extra = {n for k in keys for n in by_key[k].needs} - keys
        keys |= extra
        grow = bool(extra)
    return [e for e in experiments if e.key in keys]


def nearest(rows, value: float, key=lambda r: r):
    """The element of ``rows`` whose ``key`` is closest to ``value``."""
    return min(rows, key=lambda r: abs(key(r) - value))
