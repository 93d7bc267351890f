"""``xhap evaluate`` as a function: every receiver's Table II row and burst horizon on one or
more datasets, their independent parts through one executor.

    from xhap.experiments.scoring import Scoring, score_datasets
    runs = score_datasets([cfg_a, cfg_b], ["xhap", "ridge"], workers=2)   # one dict each

A receiver's work is cut into parts that give the same numbers wherever they run: its
one-step estimates on the test windows in chunks of rows, and its burst rollouts in chunks of
bursts. Every row of an inference batch is computed alone (``estimators.base``; chunks are
whole batches), so a chunk's rows equal the whole run's. The parts of every (dataset,
receiver) go through one :class:`xhap.executor.Executor`: in this process (``workers = 1``),
side by side in local processes, or on a Dask cluster. The latency columns are measured
afterwards in this process, one receiver at a time, with nothing running beside them; the
scores are kept in the score cache under the same keys as a serial run's.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .. import compute
from ..config import Config, from_dict, to_dict
from ..errors import XhapError
from ..estimators import window_of
from ..estimators.base import INFERENCE_BATCH
from ..estimators.loading import load_for
from ..evaluation import (
    Windows,
    horizon_rollouts,
    horizon_score,
    horizon_windows,
    predict,
    score,
    windows_for,
)
from ..executor import Executor
from ..resources import require_memory
from ..score_cache import ScoreCache, data_hash
from .model_table import horizon_settings, row, sessions_hash

MIN_WINDOWS = 100      # fewer and a restoration share is a handful of windows, not a rate
ROWS_PER_PART = 16 * INFERENCE_BATCH       # one-step windows per part (whole batches)
BURSTS_PER_PART = 2 * INFERENCE_BATCH      # bursts of 50 steps per part


@dataclass(frozen=True)
class Scoring:
    """What ``xhap evaluate`` scores: every ``stride``-th test window one step ahead, bursts
    from every ``horizon_stride``-th one (0: none), ``latency_calls`` batch-1 calls."""

    stride: int = 10
    horizon_stride: int = 100
    latency_calls: int = 500


@dataclass
class Scored:
    """One dataset's rows: ``models[name]`` is Table II's row (+ ``"horizon"``)."""

    ds: object                  # the opened dataset (xhap.datasets.Dataset)
    models: dict
    ests: dict = field(default_factory=dict)     # the receivers scored, as loaded


class _Dataset:
    """One dataset's test windows, estimators and data hashes (built once per process)."""

    def __init__(self, cfg: Config, names, weights_dir: str | None, s: Scoring):
        from ..datasets import open_dataset

        self.cfg, self.s, self.weights_dir = cfg, s, weights_dir
        self.ds = open_dataset(cfg)
        self.L = cfg.data.window          # for the receivers that take any window
        self.notes: list[str] = []
        self.ests = {}
        for n in names:
            self.ests[n], notes = load_for(n, weights_dir, self.ds, cfg.data.world,
                                           cfg.restoration.handover,
                                           cfg.restoration.handover_blend)
            self.notes.extend(notes)
        self.test = self.ds.split.test
        self.L_all = max(window_of(e, self.L) for e in self.ests.values())
        self._val, self._bursts = None, {}

    @property
    def n_windows(self) -> int:
        return sum(max(0, len(t) - self.L_all) // self.s.stride + 1 for t in self.test)

    def need(self) -> int:
        """Bytes this dataset's scoring holds: its windows (force, operator, target; float64 at
        worst) and each receiver's estimates."""
        return self.n_windows * ((9 * self.L_all + 3) * 8 + 24 * len(self.ests))

    def check(self) -> None:
        """Refuse, before any work, a run that leaves too few windows for a rate."""
        if self.s.horizon_stride < 0:
            raise XhapError(f"--horizon-stride must be >= 0, got {self.s.horizon_stride}")
        if self.val.target.shape[0] < MIN_WINDOWS:
            raise XhapError(f"--stride {self.s.stride} leaves {self.val.target.shape[0]} test "
                            f"windows; the metrics need at least {MIN_WINDOWS} (a smaller "
                            f"--stride)")

    @property
    def val(self):
        if self._val is None:
            self._val = windows_for(self.ests.values(), self.test, self.L, stride=self.s.stride)
        return self._val

    def bursts(self, name: str):
        """The bursts of the horizon for ``name`` (its own window)."""
        L = window_of(self.ests[name], self.L)
        if L not in self._bursts:
            self._bursts[L] = horizon_windows(self.test, L, stride=self.s.horizon_stride)
        return self._bursts[L]

    def jobs(self, cache: ScoreCache):
        """(name, estimator, kind, data hash, settings, rows, rows per part) of every score
        to compute: each receiver's Table II and, with a horizon stride, its bursts; the
        hash and settings are the score cache's key."""
        on_val, on_test = self.hashes(cache)
        for n, e in self.ests.items():
            yield n, e, "table2", on_val, {"window": self.L}, self.val.target.shape[0], \
                ROWS_PER_PART
            if self.s.horizon_stride:
                yield (n, e, "horizon", on_test, horizon_settings(self.L, self.s.horizon_stride),
                       len(self.bursts(n)), BURSTS_PER_PART)

    def hashes(self, cache: ScoreCache) -> tuple[str, str]:
        """(the one-step windows' hash, the test sessions' hash): the score cache's keys."""
        if not cache.enabled:
            return "", ""
        v = self.val
        return data_hash(v.force, v.operator, v.target, v.activity), sessions_hash(self.test)


@lru_cache(maxsize=1)      # the parts come dataset by dataset: one held per worker
def _worker_dataset(config_json: str, names: tuple, weights_dir: str, s: Scoring) -> _Dataset:
    compute.use("cpu", 1)             # one process per core; parts run on the CPU only
    return _Dataset(from_dict(json.loads(config_json)), names, weights_dir or None, s)


def part(config_json: str, names: tuple, weights_dir: str, s: Scoring, name: str, kind: str,
         lo: int, hi: int) -> np.ndarray:
    """One part of a receiver's work (top-level, so it pickles): its one-step estimates of
    windows ``lo:hi`` (``kind = "table2"``) or its rollouts of bursts ``lo:hi`` ("horizon")."""
    return _rows(_worker_dataset(config_json, names, weights_dir, s), name, kind, lo, hi)


def _rows(d: _Dataset, name: str, kind: str, lo: int, hi: int) -> np.ndarray:
    e = d.ests[name]
    if kind == "table2":
        v = d.val
        return predict(e, Windows(v.force[lo:hi], v.operator[lo:hi], v.target[lo:hi],
                                  v.activity[lo:hi]), d.L)
    return horizon_rollouts(e, d.bursts(name), rows=np.arange(lo, hi))


def _chunks(n: int, size: int) -> list[tuple[int, int]]:
    return [(lo, min(n, lo + size)) for lo in range(0, n, size)]


def score_datasets(cfgs: list[Config], names, weights_dir: str | None = None,
                   s: Scoring = Scoring(), workers: int = 1, scheduler: str | None = None,
                   warn=None) -> list[Scored]:
    """Each dataset's rows: ``Scored(dataset, {name: row})``, rows as ``model_table.row``
    builds them, with ``"horizon"`` when ``s.horizon_stride``. ``workers = 1`` and no
    ``scheduler``: every receiver whole, in this process (the registry of this process, so a
    receiver registered at run time works); otherwise the parts of every (dataset, receiver)
    through one executor (each worker loads the dataset and the weights itself; on the CPU
    only), the same numbers (tested)."""
    warn = warn or (lambda m: None)
    sets = [_Dataset(c, tuple(names), weights_dir, s) for c in cfgs]
    for d in sets:
        for w in d.notes:
            warn(w)
    ex = Executor(workers, scheduler)
    parallel = ex.parallel
    if parallel and compute.device() != "cpu":
        # an accelerator's batches are larger than a part; one process drives it best
        warn(f"scoring on {compute.device()} runs in this process (--workers / --scheduler "
             f"apply to the CPU)")
        parallel = False
    # every dataset's windows stay here until the report; each local worker holds one more
    local = ex.workers if parallel and not scheduler else 0
    n_win = sum(d.n_windows for d in sets)
    require_memory(sum(d.need() for d in sets) + local * max(d.need() for d in sets),
                   f"evaluating {n_win:,} test windows (--stride {s.stride}"
                   + (f", {local} workers" if local else "") + ")",
                   "a larger --stride" + (" or fewer --workers" if local else ""))
    for d in sets:
        d.check()
    cache = ScoreCache(cfgs[0].compute.cache)
    done = [{} for _ in sets]           # (name, kind) -> its scores
    tasks, where, tails = [], [], []
    for i, d in enumerate(sets):
        cj = json.dumps(to_dict(d.cfg))
        for n, e, kind, on, st, n_rows, size in d.jobs(cache):
            hit = cache.get(kind, e, on, st)
            if hit is not None:
                done[i][n, kind] = hit
                continue
            # whole inference batches as parts; the last, partial one here: a batch of a
            # few rows can take another kernel, whose rounding depends on the thread count
            # (docs/benchmarks.md). Serially (full = 0) every row is computed here at once.
            b = int(getattr(e, "batch", INFERENCE_BATCH))
            full = n_rows - n_rows % b if parallel else 0
            for lo, hi in _chunks(full, max(b, size // b * b)):
                tasks.append((cj, tuple(names), weights_dir or "", s, n, kind, lo, hi))
                where.append((i, n, kind))
            tails.append((i, n, kind, full, n_rows, on, st))
    with ex:
        parts = ex.starmap(part, tasks, progress="evaluate") if tasks else []
    for i, n, kind, full, n_rows, on, st in tails:
        d = sets[i]
        got = [p for p, w in zip(parts, where) if w == (i, n, kind)]
        if full < n_rows or not got:           # the partial batch (or no rows at all)
            got.append(_rows(d, n, kind, full, n_rows))
        done[i][n, kind] = _assemble(d, n, kind, np.concatenate(got))
        cache.put(kind, d.ests[n], on, st, done[i][n, kind])
    runs = []
    for i, d in enumerate(sets):       # latency last, alone, in this process
        models = {}
        for n, e in d.ests.items():
            m = row(e, done[i][n, "table2"], done[i][n, "table2"]["windows"], d.L,
                    s.latency_calls)
            if s.horizon_stride:
                m["horizon"] = done[i][n, "horizon"]
            models[n] = m
        runs.append(Scored(d.ds, models, d.ests))
    return runs


def _assemble(d: _Dataset, name: str, kind: str, pred: np.ndarray) -> dict:
    """The scores of a receiver's estimates of every row, in order (a serial run's too)."""
    if kind == "horizon":
        return horizon_score(pred, d.bursts(name))
    return score(d.ests[name], pred, d.val, default_window=d.L)
