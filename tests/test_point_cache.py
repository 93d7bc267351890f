"""Experiment points on disk (xhap.experiments.point_cache): a repeated ``reproduce`` reads
each point instead of running it, gets the very objects the tasks returned, and runs a point
again whenever anything it depends on changes (config, a receiver's weights, the source)."""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from xhap.config import Config
from xhap.experiments import point_cache as pc

CALLS: list[tuple] = []


def _same(a, b) -> bool:
    """Equal values of the same types, bit for bit (nan equal to nan)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, np.generic):
        return a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, float):                 # bit for bit (-0.0 is not 0.0)
        return (math.isnan(a) and math.isnan(b)) or struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    return a == b


VALUES = [None, True, 3, -2.5, math.inf, -math.inf, math.nan, 0.1 + 0.2, "a",
          [1, (2.0, "x"), {"k": (None,)}], (), {"by_k": {"0.1": [1e-300, 5e-324]}},
          np.float32(0.1), np.float64(1 / 3), np.int64(-7), np.bool_(True),
          np.arange(6, dtype=np.int16).reshape(2, 3), np.array([0.1, np.nan], np.float32),
          np.zeros((0, 3)), {"__x": 1}, -0.0, np.float64(-0.0), np.array(1.5),
          np.array([1.0, -2.0], ">f8"), np.array([1e-3, 6e4], np.float16),
          np.array([2**64 - 1], np.uint64), np.array([True, False]), np.int8(-128)]


@pytest.mark.parametrize("v", VALUES, ids=range(len(VALUES)))
def test_values_read_back_as_the_same_objects(v):
    back = pc.decode(json.loads(json.dumps(pc.encode(v))))
    assert _same(back, v)


@pytest.mark.parametrize("v", [{1: 2}, {"__tuple__": 1}, {"__numpy__": "<f8"}, object(),
                               np.array([1j]), {1.5}, [np.array(["s"])]])
def test_values_json_cannot_carry_are_refused(v):
    with pytest.raises(pc.Uncacheable):
        pc.encode(v)


def toy_point(rt, i: int, x: float):
    """A task: records that it ran; returns mixed types (a tuple, numpy values)."""
    CALLS.append((i, x))
    return {"i": i, "pair": (x, np.float32(x) / 3), "arr": np.arange(i + 1) * x}


@dataclass(frozen=True)
class ToyResult:
    key: ClassVar[str] = "toy_points"
    title: ClassVar[str] = "Toy points"
    values: tuple = ()

    def to_json(self):
        return {"sums": [float(v["arr"].sum()) for v in self.values]}

    def table(self):
        from xhap.experiments import Table

        return Table("toy_points", ("i",), tuple((v["i"],) for v in self.values))

    def figures(self, out):
        return []

    def section(self, ctx):
        return f"<h2>{self.title}</h2>"


def toy_run(rt, executor=None, done=None):
    tasks = [(i, 0.5 * i + rt.cfg.experiments.capacity_drops) for i in range(4)]
    return ToyResult(tuple(executor.map(toy_point, rt.spec, tasks)))


@pytest.fixture
def toy(tmp_path, monkeypatch):
    from xhap.experiments import Experiment, register, unregister

    monkeypatch.setattr(pc, "cache_home", lambda: tmp_path / "cache")
    register(Experiment("toy-points", "toy_points", "toy points", toy_run))
    CALLS.clear()
    yield tmp_path
    unregister("toy-points")


def _run(cfg, out):
    from xhap.reproduce import run_all

    got = {}
    res = run_all(cfg, out, only={"toy-points"}, progress=lambda m: None, force=True)
    got["res"] = res
    got["calls"] = list(CALLS)
    CALLS.clear()
    return got


@pytest.mark.slow
def test_a_second_run_reads_every_point(toy):
    cfg = Config().replace(**{"experiments.estimators": ["zoh"], "experiments.workers": 1})
    first = _run(cfg, toy / "a")
    assert len(first["calls"]) == 4
    assert first["res"]["point_cache"] == {"points": 4, "hits": 0}
    assert len(list((toy / "cache" / "points").glob("*.json"))) == 4
    second = _run(cfg, toy / "b")
    assert second["calls"] == []                                   # nothing ran
    assert second["res"]["point_cache"] == {"points": 4, "hits": 4}
    assert second["res"]["toy_points"] == first["res"]["toy_points"]
    # any config key changes every point's key (here one the toy reads, and one it does not)
    third = _run(cfg.replace(**{"experiments.capacity_drops": 3}), toy / "c")
    assert len(third["calls"]) == 4
    fourth = _run(cfg.replace(**{"codec.k": 0.11}), toy / "d")
    assert len(fourth["calls"]) == 4
    # where a point runs is not what it computes: more workers read the same points
    pool = _run(cfg.replace(**{"experiments.workers": 2, "compute.threads": 1}), toy / "p")
    assert pool["calls"] == [] and pool["res"]["point_cache"]["hits"] == 4
    off = _run(cfg.replace(**{"compute.cache": False}), toy / "e")
    assert len(off["calls"]) == 4 and off["res"]["point_cache"] is None


@pytest.mark.slow
def test_the_stored_point_is_the_returned_object(toy):
    from xhap.experiments import Executor, Runtime

    rt = Runtime.create(Config().replace(**{"experiments.estimators": ["zoh"]}))
    ex = Executor(1, points=pc.PointCache(rt))
    a = ex.map(toy_point, rt.spec, [(2, 0.7)])
    b = ex.map(toy_point, rt.spec, [(2, 0.7)])
    assert len(CALLS) == 1 and _same(a, b)
    assert type(b[0]["pair"]) is tuple and b[0]["pair"][1].dtype == np.float32
    # another runtime's spec is not this cache's: it runs (another setting, the same data: a
    # new seed would simulate a whole dataset first)
    other = Runtime.create(Config().replace(**{"experiments.estimators": ["zoh"],
                                               "experiments.steps": 123_456}))
    ex.map(toy_point, other.spec, [(2, 0.7)])
    assert len(CALLS) == 2


@pytest.mark.slow
def test_weights_and_source_are_in_the_key(toy, monkeypatch):
    from xhap.experiments import Runtime

    rt = Runtime.create(Config().replace(**{"experiments.estimators": ["zoh", "ridge"]}))
    before = pc.context_hash(rt)
    assert pc.context_hash(rt) == before
    ridge = rt.estimator("ridge")
    ridge.W_ = ridge.W_.copy()
    ridge.W_[0, 0] = np.nextafter(ridge.W_[0, 0], np.inf)        # one weight, one ulp
    assert pc.context_hash(rt) != before
    ridge.W_[0, 0] = np.nextafter(ridge.W_[0, 0], -np.inf)
    assert pc.context_hash(rt) == before
    monkeypatch.setattr(pc, "code_hash", lambda: "another source")
    assert pc.context_hash(rt) != before


def test_nested_values_never_hash_alike():
    """The key's hash is unambiguous: neighbours that a plain concatenation of reprs would
    merge (a config with burst lengths [1, 3] against [13]) hash apart."""
    import hashlib

    from xhap.score_cache import _update

    def h(obj):
        d = hashlib.sha256()
        _update(d, obj)
        return d.hexdigest()

    pairs = [([1, 3], [13]), ({"a": {"b": 1}}, {"ab": 1}), ((1, 2), [1, [2]]), ([1, 2], (1, 2)),
             ([[1.0, 10.0]], [[1.01, 0.0]]), ("1", 1), (np.zeros(2), np.zeros((1, 2)))]
    for a, b in pairs:
        assert h(a) != h(b), (a, b)
    c = Config()
    assert h(c.replace(**{"experiments.burst_lengths": [1, 3]}).__dict__) != h(
        c.replace(**{"experiments.burst_lengths": [13]}).__dict__)


@pytest.mark.slow
def test_the_data_and_the_codecs_receivers_are_in_the_key(toy):
    from xhap.experiments import Runtime

    cfg = Config().replace(**{"experiments.estimators": ["zoh"], "codec.predictors": ["ridge"]})
    rt = Runtime.create(cfg)
    before = pc.context_hash(rt)
    ridge = rt.estimator("ridge")                  # not a runtime receiver: the codec's
    assert "ridge" not in rt.names
    ridge.W_ = ridge.W_ + 1e-12
    assert pc.context_hash(rt) != before
    ridge.W_ = ridge.W_ - 1e-12
    t = rt.dataset.split.test[0]
    keep = t.force.copy()
    t.force[7, 1] += 1e-6                          # one reported sample
    changed = pc.context_hash(rt)
    t.force[:] = keep
    assert changed != pc.context_hash(rt)


@pytest.mark.slow
def test_a_damaged_point_is_computed_again(toy):
    from xhap.experiments import Executor, Runtime

    rt = Runtime.create(Config().replace(**{"experiments.estimators": ["zoh"]}))
    ex = Executor(1, points=pc.PointCache(rt))
    first = ex.map(toy_point, rt.spec, [(1, 0.25)])
    (path,) = (toy / "cache" / "points").glob("*.json")
    path.write_text(path.read_text()[:40])         # truncated
    again = ex.map(toy_point, rt.spec, [(1, 0.25)])
    assert len(CALLS) == 2 and _same(first, again)
    stored = json.loads(path.read_text())
    stored["key"] = "0" * 64                       # another key under this file's name
    path.write_text(json.dumps(stored))
    ex.map(toy_point, rt.spec, [(1, 0.25)])
    assert len(CALLS) == 3
