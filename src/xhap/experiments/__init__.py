"""The paper's experiments (Sec. VI). Each module exports ``run(runtime, executor, done) ->
Result`` and its :class:`Experiment`; :data:`EXPERIMENTS` is the list ``xhap reproduce`` runs.

    from xhap.experiments import Runtime, min_snr
    rt = Runtime.create(cfg)                  # default dataset, shipped weights
    res = min_snr.run(rt)                     # a MinSnrResult
    res.to_json(), res.table(), res.figures(out), res.section(ctx)
"""

from .. import plugins
from ..errors import warn
from . import (
    burst,
    capacity,
    closed_loop,
    codec,
    coverage,
    data_stats,
    fec_models,
    losses,
    mcs,
    min_snr,
    model_table,
)
from .base import BASELINE, Experiment, ReportContext, Result, Table, default_set, plan
from .runtime import Executor, Runtime, RuntimeSpec

EXPERIMENTS: list[Experiment] = [data_stats.EXPERIMENT, model_table.EXPERIMENT,
                                 min_snr.EXPERIMENT, coverage.EXPERIMENT, fec_models.EXPERIMENT,
                                 mcs.EXPERIMENT, burst.EXPERIMENT, capacity.EXPERIMENT,
                                 codec.EXPERIMENT, closed_loop.EXPERIMENT, losses.EXPERIMENT]


_PLUGGED = []


def experiments() -> list[Experiment]:
    """:data:`EXPERIMENTS` with the installed packages' experiments (entry points of the group
    ``xhap.experiments``, each an :class:`Experiment`; :mod:`xhap.plugins`) appended, read
    once; a plugin that does not load or takes a name already registered is one warning line."""
    if not _PLUGGED:
        _PLUGGED.append(True)
        for name, obj in plugins.load("xhap.experiments"):
            try:
                if not isinstance(obj, Experiment):
                    raise ValueError(f"{obj!r} is not an xhap.api.Experiment")
                register(obj)
            except ValueError as exc:
                warn(f"plugin experiment {name!r} (xhap.experiments): {exc}; left out")
    return EXPERIMENTS


def register(e: Experiment) -> Experiment:
    """Add an experiment (one module with its ``run`` and ``Result``, and this one line);
    ``xhap reproduce`` and ``xhap experiment NAME`` run it like the paper's."""
    if any(x.key == e.key or x.name == e.name for x in EXPERIMENTS):
        raise ValueError(f"experiment {e.name!r} ({e.key}) is registered twice")
    EXPERIMENTS.append(e)
    return e


def unregister(name: str) -> None:
    """Remove an experiment by its CLI name (for tests that register a toy one)."""
    EXPERIMENTS[:] = [x for x in EXPERIMENTS if x.name != name]


__all__ = ["EXPERIMENTS", "experiments", "register", "unregister", "Experiment", "Result",
           "ReportContext", "Table", "BASELINE", "plan", "default_set", "Runtime", "RuntimeSpec",
           "Executor",
           "losses", "model_table", "min_snr", "coverage", "mcs", "burst", "capacity",
           "data_stats", "fec_models", "codec", "closed_loop"]
