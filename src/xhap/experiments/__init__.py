"""The paper's experiments (Sec. VI). Each module exports ``run(runtime, executor, done) ->
Result`` and its :class:`Experiment`; :data:`EXPERIMENTS` is the list ``xhap reproduce`` runs.

    from xhap.experiments import Runtime, min_snr
    rt = Runtime.create(cfg)                  # default dataset, shipped weights
    res = min_snr.run(rt)                     # a MinSnrResult
    res.to_json(), res.table(), res.figures(out), res.section(ctx)
"""

from . import (
    burst,
    capacity,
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

EXPERIMENTS: tuple[Experiment, ...] = (data_stats.EXPERIMENT, model_table.EXPERIMENT,
                                       min_snr.EXPERIMENT,
                                       coverage.EXPERIMENT, fec_models.EXPERIMENT,
                                       mcs.EXPERIMENT, burst.EXPERIMENT, capacity.EXPERIMENT,
                                       losses.EXPERIMENT)

__all__ = ["EXPERIMENTS", "Experiment", "Result", "ReportContext", "Table", "BASELINE", "plan",
           "default_set", "Runtime", "RuntimeSpec", "Executor", "losses", "model_table",
           "min_snr", "coverage", "mcs",
           "burst", "capacity", "data_stats", "fec_models"]
