"""The paper's experiments (Sec. VI), each a function over a :class:`Runtime`.

    from xhap.experiments import Runtime, min_snr_vs_threshold
    rt = Runtime.create(cfg)                  # default dataset, shipped weights, executor
    res = min_snr_vs_threshold(rt)
"""

from .burst import burst_error
from .capacity import network_capacity
from .coverage_exp import cell_edge
from .mcs import plr_vs_threshold
from .min_snr import min_snr_vs_threshold
from .model_table import model_table
from .runtime import Executor, Runtime

__all__ = ["Runtime", "Executor", "min_snr_vs_threshold", "cell_edge", "plr_vs_threshold",
           "burst_error", "network_capacity", "model_table"]
