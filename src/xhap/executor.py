"""Where independent tasks run: serially, in a local process pool, or on a Dask cluster.

A task is a top-level function and a tuple of arguments (seeds included), so every backend
gives the same numbers as a serial run. The link commands hand it the segments of a long run
(:func:`xhap.link.simulate.simulate_plr`, :func:`xhap.link.search.min_snr_parallel`), the
experiments the points of a sweep
(:class:`xhap.experiments.runtime.Executor`, which adds the runtime each point needs).
"""

from __future__ import annotations

import os


class Executor:
    """``starmap(fn, tasks)`` over a process pool, a Dask cluster, or serially (workers=1)."""

    def __init__(self, workers: int = 0, scheduler: str | None = None):
        self.scheduler = scheduler or None
        self.workers = workers or (os.cpu_count() or 1)
        self._pool = None
        self._client = None

    @property
    def parallel(self) -> bool:
        return bool(self.scheduler) or self.workers > 1

    def starmap(self, fn, tasks: list[tuple], progress: str | None = None) -> list:
        """``[fn(*t) for t in tasks]``, in task order. ``progress``: a bar of that name on
        stderr, one tick per finished task (for runs of more than one task)."""
        tasks = list(tasks)
        if not tasks:
            return []
        if self.scheduler:
            self._dask()                # a bad address fails before any bar is drawn
        bar = None
        if progress and len(tasks) > 1:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), unit="task", desc=progress, leave=False)
        try:
            if not self.parallel:
                out = []
                for t in tasks:
                    out.append(fn(*t))
                    if bar is not None:
                        bar.update(1)
                return out
            if self.scheduler:
                return self._dask_map(fn, tasks, bar)
            return self._pool_map(fn, tasks, bar)
        finally:
            if bar is not None:
                bar.close()

    def _pool_map(self, fn, tasks, bar) -> list:
        from concurrent.futures import as_completed

        pool = self._process_pool()
        futures = {pool.submit(fn, *t): i for i, t in enumerate(tasks)}
        out: list = [None] * len(tasks)
        try:
            for f in as_completed(futures):
                out[futures[f]] = f.result()
                if bar is not None:
                    bar.update(1)
        except BaseException:
            for f in futures:           # one failed (or ^C): do not run the rest
                f.cancel()
            raise
        return out

    def _dask_map(self, fn, tasks, bar) -> list:
        from dask.distributed import as_completed

        client = self._dask()
        futures = client.map(fn, *zip(*tasks), pure=False)
        if bar is not None:
            for _ in as_completed(futures):
                bar.update(1)
        return client.gather(futures)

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
                from .errors import XhapError

                raise XhapError("--scheduler needs dask[distributed] "
                                "(pip install 'xhap[cluster]')") from None
            try:
                self._client = Client(self.scheduler)
            except (ValueError, TypeError) as exc:     # a malformed address
                from .errors import XhapError

                raise XhapError(f"--scheduler {self.scheduler!r}: {exc}") from None
        return self._client

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
