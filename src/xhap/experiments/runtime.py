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
import os
from dataclasses import dataclass
from functools import lru_cache

from ..config import Config, from_dict, to_dict
from ..estimators import resolve, window_of
from ..restoration import Stream, StreamRestorer

BASELINE = "baseline"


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
        self.val = val
        self.stream = Stream.from_traces(val)
        self.L = self.cfg.data.window          # for the receivers that take any window
        self.names = resolve(self.cfg.experiments.estimators, "experiments.estimators")
        self._est: dict = {}
        self._rest: dict = {}
        self.warnings: list[str] = []          # one line each: foreign or missing weights

    @classmethod
    def create(cls, cfg: Config, weights_dir: str | None = None, progress=None) -> Runtime:
        import json

        spec = RuntimeSpec(json.dumps(to_dict(cfg)), weights_dir or "")
        return cls(spec, progress)

    def estimator(self, name: str):
        """``name`` with weights from the weights folder (``NAME.safetensors``), else the
        shipped ones; weights trained on other data than this dataset's add a warning."""
        if name not in self._est:
            from ..datasets.provenance import load_for

            self._est[name], notes = load_for(name, self.spec.weights_dir, self.dataset,
                                              self.cfg.data.world)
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

    torch.set_num_threads(1)
    return Runtime(spec)


def call(fn, spec: RuntimeSpec, args: tuple):
    """Run ``fn(runtime, *args)`` inside a worker (top-level, so it pickles)."""
    return fn(worker_runtime(spec), *args)


class Executor:
    """map(fn, list of args) over a process pool, a Dask cluster, or serially (workers=1)."""

    def __init__(self, workers: int = 0, scheduler: str | None = None):
        self.scheduler = scheduler
        self.workers = workers or (os.cpu_count() or 1)
        self._pool = None
        self._client = None

    def map(self, fn, spec: RuntimeSpec, tasks: list[tuple]) -> list:
        if not tasks:
            return []
        if self.scheduler:
            client = self._dask()
            futures = client.map(call, [fn] * len(tasks), [spec] * len(tasks), tasks,
                                 pure=False)
            return client.gather(futures)
        if self.workers <= 1:
            return [call(fn, spec, t) for t in tasks]
        pool = self._process_pool()
        return list(pool.map(call, [fn] * len(tasks), [spec] * len(tasks), tasks))

    def _process_pool(self):
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # spawn, not fork: forking a process that has run torch's thread pools can hang
            self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"))
        return self._pool

    def _dask(self):
        if self._client is None:
            try:
                from dask.distributed import Client
            except ImportError:
                from ..errors import XhapError

                raise XhapError("--scheduler needs dask[distributed] "
                                "(pip install 'xhap[cluster]')") from None
            self._client = Client(self.scheduler)
        return self._client

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None


def link_for(cfg: Config, mcs: str, rate: float):
    return dataclasses.replace(cfg.link, mcs=mcs, code_rate=rate)
