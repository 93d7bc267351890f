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

from ..errors import XhapError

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
        return self.cfg.restoration.headline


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
    # it searches or sweeps the mean SNR: it needs an SNR-driven loss model (link.loss.model)
    needs_snr: bool = False
    # not in the default set under an SNR-driven loss model (it then adds nothing new)
    optional: bool = False
    # it re-simulates the built-in world's sessions: not in the default set on a recorded
    # dataset (data.source), refused there when asked for
    builtin_only: bool = False


def default_set(experiments, snr_driven: bool = True) -> tuple[set[str], list[Experiment]]:
    """(the keys ``xhap reproduce`` runs by default, the experiments it leaves out): every
    one but the optional ones under an SNR-driven loss model; under another, those that do
    not need the SNR, the optional ones included."""
    if snr_driven:
        return {e.key for e in experiments if not e.optional}, []
    return ({e.key for e in experiments if not e.needs_snr},
            [e for e in experiments if e.needs_snr])


def plan(experiments, wanted: set[str], snr_driven: bool = True,
         loss_model: str = "snr") -> list[Experiment]:
    """The experiments of ``wanted`` (keys or CLI names) and what they need, in list order;
    one that needs an SNR-driven loss model under another is refused."""
    by_key = {e.key: e for e in experiments}
    by_name = {e.name: e.key for e in experiments}
    unknown = [w for w in wanted if w not in by_key and w not in by_name]
    if unknown:
        raise XhapError(f"unknown experiment {unknown[0]!r} (known: {', '.join(by_name)})")
    keys = {w if w in by_key else by_name[w] for w in wanted}
    grow = True
    while grow:
        extra = {n for k in keys for n in by_key[k].needs} - keys
        keys |= extra
        grow = bool(extra)
    out = [e for e in experiments if e.key in keys]
    bad = [e for e in out if e.needs_snr and not snr_driven]
    if bad:
        raise XhapError(f"experiment {bad[0].name!r} searches or sweeps the mean SNR: it needs "
                        f"an SNR-driven loss model (link.loss.model = 'snr'), not "
                        f"{loss_model!r}; 'losses' runs under any")
    return out
