"""Results of experiment points kept on disk, so that ``reproduce`` never runs the same point
twice: an interrupted or repeated run, or ``xhap experiment NAME`` after a ``reproduce``,
reads the points it has already computed.

A point is one task of an experiment's sweep, ``fn(runtime, *args)`` (a min-SNR search of one
receiver and seed, one burst or MCS sweep, one coded stream, ...). Its result is stored under
a key made of everything it can depend on:

* the function (module and name) and its arguments (hashed, arrays included);
* the whole configuration (the runtime's config: a change of any key misses, but for the
  number of worker processes and torch's CPU threads, which decide where a point runs, not
  what it computes);
* every receiver of the runtime and every one the codec's settings name, by name, class,
  window and weights (:func:`xhap.score_cache.receiver_hash`), and the dataset's sessions
  (which split each is in, and its times, positions, velocities, forces, contact flags and
  metadata);
* the xhap package (:func:`xhap.score_cache.code_hash`: every source and data file: the
  FEC tables, the shipped weights), numpy's, scipy's and torch's versions, the Python, the
  CPU (model and flags) and torch's CPU kernels (float rounding may differ across them), the
  device torch runs on and, on CUDA, its CUDA and cuDNN versions and the GPU's name.

Values are JSON with tagged tuples and numpy values, so a stored point reads back as the
very object the task returned (same types, same bits; a NaN's sign bit is not kept); a
value that cannot be written so is not stored (computed every time). Files live in
``$XHAP_CACHE/points/``, one per point with its whole key, written atomically; one that does
not parse or holds another key is ignored and rewritten. ``[compute] cache = false`` or
``--no-cache`` turns it off. Nothing here measures the machine: latency and memory
are never experiment points.
"""

from __future__ import annotations

import hashlib
import json
import platform
from pathlib import Path

import numpy as np

from .. import compute
from ..errors import XhapError
from ..io import cache_home, write_json
from ..realtime.native import cpu_id
from ..score_cache import _update, code_hash, receiver_hash

VERSION = 1
MISSING = object()
# where a point runs, never what it computes (tests/test_experiments.py: a pool of workers
# gives the serial numbers; torch's CPU threads do not change a result)
NOT_IN_KEY = (("experiments", "workers"), ("compute", "threads"))


class Uncacheable(TypeError):
    """A value the JSON encoding cannot carry exactly."""


def encode(v):
    """A JSON-able form of ``v`` that :func:`decode` turns back into an equal object of the
    same types: None, bool, int, float (inf and nan too), str, list, tuple, dict with str keys,
    numpy scalars and arrays (any numeric dtype); anything else raises :class:`Uncacheable`."""
    if v is None or type(v) in (bool, int, float, str):
        return v
    if type(v) is list:
        return [encode(x) for x in v]
    if type(v) is tuple:
        return {"__tuple__": [encode(x) for x in v]}
    if type(v) is dict:
        if not all(type(k) is str for k in v) or "__tuple__" in v or "__numpy__" in v:
            raise Uncacheable("a dict whose keys are not plain strings")
        return {k: encode(x) for k, x in v.items()}
    if isinstance(v, (np.ndarray, np.generic)) and v.dtype.kind in "biuf":
        a = np.asarray(v)
        return {"__numpy__": a.dtype.str, "shape": list(a.shape), "scalar": a.ndim == 0
                and isinstance(v, np.generic), "data": a.ravel().tolist()}
    raise Uncacheable(f"a {type(v).__name__}")


def decode(v):
    if type(v) is list:
        return [decode(x) for x in v]
    if type(v) is dict:
        if "__tuple__" in v:
            return tuple(decode(x) for x in v["__tuple__"])
        if "__numpy__" in v:
            a = np.array(v["data"], dtype=np.dtype(v["__numpy__"])).reshape(v["shape"])
            return a[()] if v["scalar"] else a
        return {k: decode(x) for k, x in v.items()}
    return v


def _traces(ds):
    split = ds.split
    yield [len(split.train), len(split.val), len(split.test)]        # where each session is
    for t in (*split.train, *split.val, *split.test):
        yield t.t, t.pos, t.vel, t.force, t.contact, t.meta


def _receivers(rt) -> list[str]:
    """Every receiver a point may load: the runtime's and those the codec's settings name."""
    c = rt.cfg.codec
    extra = {*c.predictors, c.predictor, c.restorer} - {"", None}
    return sorted({*rt.names, *extra})


def _machine() -> list:
    """What float rounding may depend on beyond the libraries: the CPU (model and flags, as
    the native kernel's build cache keys it), the Python, and an accelerator's stack."""
    import torch

    out = [platform.machine(), platform.python_version(), cpu_id(),
           torch.backends.cpu.get_cpu_capability()]
    dev = compute.device()
    out.append(dev)
    if dev.startswith("cuda"):
        out += [torch.version.cuda, torch.backends.cudnn.version(),
                torch.cuda.get_device_name()]
    return out


def context_hash(rt) -> str:
    """What every point of runtime ``rt`` depends on beyond its own arguments."""
    import scipy
    import torch

    cfg = json.loads(rt.spec.config_json)
    for section, key in NOT_IN_KEY:
        cfg.get(section, {}).pop(key, None)
    h = hashlib.sha256()
    _update(h, [VERSION, code_hash(), cfg, np.__version__, scipy.__version__,
                torch.__version__, _machine()])
    for name in _receivers(rt):
        try:
            what = receiver_hash(rt.estimator(name))
        except XhapError as exc:            # not trained here: the reason is the state
            what = f"unavailable: {exc}"
        _update(h, [name, what])
    for item in _traces(rt.dataset):
        _update(h, list(item))
    return h.hexdigest()


class PointCache:
    """The stored points of one runtime: ``get(fn, args)`` (or :data:`MISSING`) and
    ``put(fn, args, value)``. ``hits`` and ``points`` count the lookups."""

    def __init__(self, rt, root: Path | None = None):
        self.spec = rt.spec
        self.root = root or cache_home() / "points"
        self.context = context_hash(rt)
        self.hits = self.points = 0

    def _key(self, fn, args: tuple) -> str:
        h = hashlib.sha256()
        _update(h, [self.context, fn.__module__, fn.__qualname__, list(args)])
        return h.hexdigest()

    def _path(self, fn, key: str) -> Path:
        return self.root / f"{fn.__module__.rsplit('.', 1)[-1]}-{key[:32]}.json"

    def get(self, fn, args: tuple):
        self.points += 1
        key = self._key(fn, args)
        try:
            stored = json.loads(self._path(fn, key).read_text())
            if stored["key"] != key:            # the whole digest, not only the file name's
                return MISSING
            value = decode(stored["value"])
        except (OSError, ValueError, KeyError, TypeError):
            return MISSING
        self.hits += 1
        return value

    def put(self, fn, args: tuple, value) -> None:
        key = self._key(fn, args)
        try:
            write_json(self._path(fn, key), {"function": f"{fn.__module__}.{fn.__qualname__}",
                                             "key": key, "value": encode(value)})
        except (Uncacheable, OSError):
            pass                # not storable, or a read-only cache: computed next time too
