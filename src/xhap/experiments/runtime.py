"""What every experiment needs: the evaluation stream, the estimators, their one-step caches,
and one executor for the independent points of a sweep.

Points run in a local process pool by default, or on a Dask distributed cluster when a
scheduler address is given. A task is a plain function of its arguments (seeds included), so a
pool or a cluster gives the same numbers as a serial run. Each worker process rebuilds the
runtime once from a :class:`RuntimeSpec` (the config as JSON, the weights folder): it loads
the dataset from the cache and the estimators from their weights, and fills its own one-step
caches lazily, so nothing heavy is sent with the tasks.

Each estimator restores with its own window (the one its weights were trained with; the
receivers that take any window use ``data.window``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

from ..config import Config, from_dict, to_dict
from ..estimators import resolve, window_of
from ..estimators.loading import load_for, not_trained
from ..executor import Executor as BaseExecutor
from ..restoration import Stream, StreamRestorer
from .point_cache import MISSING


@dataclass(frozen=True)
class RuntimeSpec:
    config_json: str
    weights_dir: str = ""

    def config(self) -> Config:
        import json

        return from_dict(json.loads(self.config_json))


class Runtime:
    def __init__(self, spec: RuntimeSpec, progress=None):
        self.spec = spec
        self.cfg = spec.config()
        self.progress = progress or (lambda msg: None)
        from ..datasets import open_dataset

        self.dataset = open_dataset(self.cfg, progress=self.progress)
        self.split = self.dataset.split
        n = self.cfg.experiments.stream_samples
        # the reported sessions (the test split), cut to stream_samples each when set
        val = [t if n == 0 or len(t) <= n else t.slice(0, n) for t in self.split.test]
        self.reported = val             # the reported sessions (Split.val is selection)
        self.stream = Stream.from_traces(val)
        self.L = self.cfg.data.window          # for the receivers that take any window
        self._est: dict = {}
        self._rest: dict = {}
        self.warnings: list[str] = []          # one line each: foreign or missing weights
        names = resolve(self.cfg.experiments.estimators, "experiments.estimators")
        why = {n: not_trained(n, spec.weights_dir, self.cfg.data.world) for n in names}
        self.not_trained = tuple(n for n in names if why[n])
        self.warnings.extend(why[n] for n in self.not_trained)
        self.names = tuple(n for n in names if not why[n])

    @classmethod
    def create(cls, cfg: Config, weights_dir: str | None = None, progress=None) -> Runtime:
        import json

        spec = RuntimeSpec(json.dumps(to_dict(cfg)), weights_dir or "")
        return cls(spec, progress)

    def estimator(self, name: str):
        """``name`` with weights from the weights folder (``NAME.safetensors``), else the
        shipped ones; weights trained on other data than this dataset's add a warning."""
        if name not in self._est:
            r = self.cfg.restoration
            self._est[name], notes = load_for(name, self.spec.weights_dir, self.dataset,
                                              self.cfg.data.world, r.handover,
                                              r.handover_blend)
            self.warnings.extend(notes)
        return self._est[name]

    def window(self, name: str) -> int:
        """The window ``name`` runs with: its weights', or ``data.window``."""
        return window_of(self.estimator(name), self.L)

    def restorer(self, name: str) -> StreamRestorer:
        """The estimator's restorer over the evaluation stream (lazy one-step cache)."""
        if name not in self._rest:
            self._rest[name] = StreamRestorer(self.estimator(name), self.stream,
                                              self.window(name))
        return self._rest[name]


@lru_cache(maxsize=4)
def worker_runtime(spec: RuntimeSpec) -> Runtime:
    """The runtime of a worker process, built once per spec."""
    import torch

    from .. import compute

    torch.set_num_threads(1)          # one process per core
    compute.use(spec.config().compute.device)
    return Runtime(spec)


def call(fn, spec: RuntimeSpec, args: tuple):
    """Run ``fn(runtime, *args)`` inside a worker (top-level, so it pickles)."""
    return fn(worker_runtime(spec), *args)


class Executor(BaseExecutor):
    """The experiments' executor: ``map(fn, spec, tasks)`` runs ``fn(runtime, *task)`` with
    the runtime of ``spec`` rebuilt once per worker process. With ``points`` (a
    :class:`~xhap.experiments.point_cache.PointCache` of that runtime) the tasks it holds are
    read from it and only the others run (and are stored)."""

    def __init__(self, workers: int = 0, scheduler: str | None = None, points=None):
        super().__init__(workers, scheduler)
        self.points = points

    def map(self, fn, spec: RuntimeSpec, tasks: list[tuple]) -> list:
        pc = self.points
        if pc is None or pc.spec != spec:
            return self.starmap(call, [(fn, spec, t) for t in tasks])
        out = [pc.get(fn, t) for t in tasks]
        todo = [i for i, v in enumerate(out) if v is MISSING]
        for i, v in zip(todo, self.starmap(call, [(fn, spec, tasks[i]) for i in todo])):
            pc.put(fn, tasks[i], v)
            out[i] = v
        return out


def link_for(cfg: Config, mcs: str, rate: float):
    return dataclasses.replace(cfg.link, mcs=mcs, code_rate=rate)
