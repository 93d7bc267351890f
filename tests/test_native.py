"""The native (C) xhap kernel: equal to PyTorch, its split forward equal to its whole one, the
speculating restorer equal to the plain one, the portable (non-AVX-512) build equal too, and
clean one-line errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from xhap.errors import XhapError
from xhap.estimators import load
from xhap.realtime import Restorer, native
from xhap.restoration import restore_loop

# skip only where no C compiler exists at all; a compiler that fails must fail these tests
pytestmark = pytest.mark.skipif(not native.has_compiler(), reason="no C compiler on this machine")


def _inputs(B, L, seed=1):
    rng = np.random.default_rng(seed)
    f = (rng.normal(size=(B, L, 3)) * 0.8).astype(np.float32)
    o = (rng.normal(size=(B, L, 6)) * 0.05).astype(np.float32)
    return f, o


def _random_xhap(seed=3, output="absolute", base=None):
    """An xhap with random weights and a non-trivial normaliser (not the shipped one)."""
    from xhap.config import TrainConfig
    from xhap.estimators import Normalizer, get

    base = base or ("zoh" if output == "delta" else "none")
    est = get("xhap").build(20, TrainConfig(output=output, base=base))
    torch.manual_seed(seed)
    with torch.no_grad():
        for p in est.module.core.parameters():
            p.copy_(torch.randn_like(p) * 0.2)
    rng = np.random.default_rng(seed)
    est.module.set_normalizer(Normalizer(rng.normal(size=3), rng.uniform(0.2, 2, 3),
                                         rng.normal(size=6) * 0.1, rng.uniform(0.01, 1, 6),
                                         rng.uniform(0.005, 0.05, 3)))
    return est


@pytest.mark.parametrize("which", ["shipped", "random", "random-delta"])
@pytest.mark.parametrize("B,L", [(1, 20), (7, 20), (3, 5), (2, 1), (1, 64)])
def test_native_equals_torch(which, B, L):
    est = (load("xhap") if which == "shipped" else
           _random_xhap(output="delta" if which.endswith("delta") else "absolute"))
    nat = native.NativeXHap.from_estimator(est)
    f, o = _inputs(B, L)
    ref = est.predict(f, o)
    got = nat.predict(f, o)
    assert got.shape == (B, 3) and got.dtype == np.float32
    assert np.abs(got - ref).max() <= 1e-5 * max(1.0, np.abs(ref).max())


@pytest.mark.parametrize("output", ["absolute", "delta"])
def test_split_equals_whole_and_finish_is_repeatable(output):
    nat = native.NativeXHap.from_estimator(_random_xhap(output=output))
    for L in (1, 2, 20):
        f, o = _inputs(1, L, seed=L)
        whole = nat.predict(f, o)[0]
        nat.prepare(f[0], o[0, :-1])
        a = nat.finish(o[0, -1])
        b = nat.finish(o[0, -1])
        assert np.array_equal(a, whole) and np.array_equal(a, b)
        # a different newest operator state gives a different answer from the same prepare
        assert not np.array_equal(nat.finish(o[0, -1] + 0.5), whole)


def _ridge_xhap(seed=4):
    """A random xhap whose delta is added to a (random) fitted ridge, train.base = ridge."""
    from xhap.estimators.classical import Ridge

    est = _random_xhap(seed, output="delta", base="ridge")
    rng = np.random.default_rng(seed)
    n = 20 * 9 + 3
    est.module.anchor.set_ridge(Ridge(20).load_state(
        {"mean": rng.normal(size=n) * 0.1, "std": rng.uniform(0.1, 1, n),
         "W": rng.normal(size=(n, 3)) * 0.01, "b": rng.normal(size=3) * 0.1}))
    return est


def test_native_ridge_base_equals_torch_whole_and_split():
    est = _ridge_xhap()
    nat = native.NativeXHap.from_estimator(est)
    f, o = _inputs(5, 20, seed=9)
    ref = est.predict(f, o)
    assert np.abs(nat.predict(f, o) - ref).max() <= 1e-5 * max(1.0, np.abs(ref).max())
    for b in range(2):
        nat.prepare(f[b], o[b, :-1])
        got = nat.finish(o[b, -1])
        assert np.abs(got - ref[b]).max() <= 1e-5 * max(1.0, np.abs(ref).max())
    with pytest.raises(XhapError, match="ridge base takes windows of 20"):
        nat.prepare(f[0, :5], o[0, :4])


def test_finish_before_prepare_and_bad_shapes():
    nat = native.NativeXHap.from_estimator(load("xhap"))
    with pytest.raises(XhapError, match="before prepare"):
        nat.finish(np.zeros(6, np.float32))
    f, o = _inputs(1, 20)
    with pytest.raises(XhapError, match=r"\[B, L<=256, 3\]"):
        nat.predict(f[:, :, :2], o)
    with pytest.raises(XhapError, match="differ"):
        nat.predict(f, o[:, :10])
    with pytest.raises(XhapError, match="L<=256"):
        nat.predict(np.zeros((1, 300, 3)), np.zeros((1, 300, 6)))
    with pytest.raises(XhapError, match="prepare needs"):
        nat.prepare(f[0], o[0])                  # operator must be L-1 long
    assert nat.prepare(f[0], o[0, :-1]) == nat.ticket
    with pytest.raises(XhapError, match="operator state"):
        nat.finish(np.zeros(5))
    assert nat.predict(np.zeros((0, 20, 3)), np.zeros((0, 20, 6))).shape == (0, 3)


@pytest.mark.slow
def test_speculating_restorer_equals_plain_and_offline():
    from xhap.traces.dataset import _one

    tr = _one(("dyn_push", 0, 13, 4.0)).slice(500, 2500)
    f, o = tr.force.astype(np.float32), tr.operator.astype(np.float32)
    rng = np.random.default_rng(2)
    lost = rng.random(len(f)) < 0.1
    lost[300:330] = True                          # a burst: autoregressive finishes
    est = load("xhap")
    nat = native.NativeXHap.from_estimator(est)
    L = est.window
    spec, plain = Restorer(nat, L), Restorer(nat, L)
    assert spec.can_speculate
    got_s, got_p, finishes = [], [], 0
    calls = {"finish": 0}
    real_finish = nat.finish

    def counting_finish(x):
        calls["finish"] += 1
        return real_finish(x)

    for i in range(len(f)):
        nat.finish = counting_finish
        got_s.append(spec.step(None if lost[i] else f[i], o[i]))
        finishes += spec.prepare_next()
        nat.finish = real_finish
        got_p.append(plain.step(None if lost[i] else f[i], o[i]))
    got_s, got_p = np.array(got_s), np.array(got_p)
    assert np.array_equal(got_s, got_p)
    # the plain restorer's predicts on the shared kernel overwrite some prepares: those ticks
    # fall back to predict (same numbers), the others finish
    assert 0 < calls["finish"] < spec.estimated and finishes > 0
    # alone, every estimate after the buffer filled goes through finish, with the same numbers
    spec = Restorer(nat, L)
    calls["finish"] = 0
    nat.finish = counting_finish
    got = []
    for i in range(len(f)):
        got.append(spec.step(None if lost[i] else f[i], o[i]))
        spec.prepare_next()
    nat.finish = real_finish
    assert np.array_equal(np.array(got), got_p)
    assert calls["finish"] == spec.estimated > 30
    ref = restore_loop(f, o, lost, est, L, 0.1, "deployable").stream
    assert np.abs(got_s - ref).max() <= 1e-5


def test_portable_build_equals_torch():
    """The plain-C path (no AVX-512), as built on machines without it."""
    path = native.build(["-O2", "-march=x86-64", "-fPIC", "-shared", "-std=c11"])
    lib = native.load_library(path)
    assert lib.xhapk_has_avx512() == 0
    est = _random_xhap(5)
    nat = native.NativeXHap.from_estimator(est, lib)
    f, o = _inputs(4, 20, seed=9)
    ref = est.predict(f, o)
    assert np.abs(nat.predict(f, o) - ref).max() <= 1e-5 * max(1.0, np.abs(ref).max())


def test_build_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("XHAP_CACHE", str(tmp_path))
    p1 = native.build()
    mtime = p1.stat().st_mtime_ns
    assert native.build() == p1 and p1.stat().st_mtime_ns == mtime
    # the library and its sha256 stamp, no temporary left behind
    assert sorted(q.name for q in p1.parent.iterdir()) == [p1.name, p1.name + ".sha256"]


@pytest.mark.slow
def test_no_compiler_is_one_clear_line(tmp_path):
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc"), "XHAP_CACHE": str(tmp_path)}
    code = ("from xhap.realtime import native; print(native.available())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False"
    # a small trace of its own: the default dataset would be simulated into the empty cache
    from xhap.traces.formats import save_csv
    from xhap.traces.simulator import simulate

    trace = save_csv(simulate("rb_tap", 0, 7).slice(0, 400), tmp_path / "t.csv")
    out = subprocess.run([sys.executable, "-m", "xhap.cli.main", "teleop", "demo",
                          "--backend", "native", "--seconds", "0.1", "--trace", str(trace)],
                         env=env, capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "C compiler" in out.stderr


@pytest.mark.slow
def test_bench_latency_cli_json():
    out = subprocess.run([sys.executable, "-m", "xhap.cli.main", "bench", "latency",
                          "--models", "xhap,zoh", "--backends", "native", "--calls", "200",
                          "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert set(res) == {"xhap/native", "xhap/native-split", "zoh/numpy"}
    for v in res.values():
        # exactly the calls asked for (no budget); a sanity bound loose enough for a loaded
        # machine (a median of 10 ms, a p99.9 of 1 s) that a unit slip (ns read as us) breaks
        assert v["calls"] == 200 and 0 < v["p50_us"] < 10_000 and v["p999_us"] < 1e6
    assert res["xhap/native-split"]["prepare_p50_us"] > 0
    bad = subprocess.run([sys.executable, "-m", "xhap.cli.main", "bench", "latency",
                          "--backends", "cuda"], capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown backend" in bad.stderr
    for size, phrase in (("1e12", "is more than"), ("0", "must be positive"),
                         ("2.5", "must be an integer")):
        bad = subprocess.run([sys.executable, "-m", "xhap.cli.main", "bench", "latency",
                              "--calls", size], capture_output=True, text=True)
        assert bad.returncode == 2 and phrase in bad.stderr and "Traceback" not in bad.stderr
    # a time budget ends the timing after MIN_CALLS calls (150 ms of native calls > 10 ms)
    out = subprocess.run([sys.executable, "-m", "xhap.cli.main", "bench", "latency",
                          "--models", "xhap", "--backends", "native", "--calls", "5000",
                          "--budget-s", "0.01", "--json"], capture_output=True, text=True)
    from xhap.realtime.latency import MIN_CALLS

    assert out.returncode == 0 and json.loads(out.stdout)["xhap/native"]["calls"] == MIN_CALLS


@pytest.mark.slow
def test_refused_flags_fall_back_to_portable(tmp_path, monkeypatch):
    monkeypatch.setenv("XHAP_CACHE", str(tmp_path))
    monkeypatch.setattr(native, "native_flags", lambda: ["-mno-such-flag", *native.PORTABLE_FLAGS])
    path = native.build()
    assert native.load_library(path).xhapk_has_avx512() == 0


@pytest.mark.slow
def test_a_broken_kernel_fails_the_native_tests(tmp_path):
    """A kernel that does not compile makes the native tests fail, not skip."""
    broken = tmp_path / "xhap_kernel.c"
    broken.write_text("#error deliberately broken\n" + native.SOURCE.read_text())
    env = {**os.environ, "XHAP_NATIVE_SOURCE": str(broken), "XHAP_CACHE": str(tmp_path / "c")}
    r = subprocess.run([sys.executable, "-m", "pytest", "-o", "addopts=", "-x", "--tb=line",
                        "-p", "no:cacheprovider", "-rfs", __file__, "-k",
                        "equals_torch and random"], capture_output=True, text=True, env=env)
    assert r.returncode == 1, r.stdout[-2000:]
    assert "FAILED" in r.stdout and "SKIPPED" not in r.stdout
    assert "deliberately broken" in r.stdout


@pytest.mark.slow
def test_a_truncated_cached_kernel_is_rebuilt_not_loaded(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XHAP_CACHE", str(tmp_path))       # a build no process has loaded
    path = native.build()
    whole = path.read_bytes()
    # a crash half-way through a copy: a new, shorter file in its place (written beside and
    # renamed, as a copy that a process with the old one mapped would see)
    part = path.with_name(path.name + ".part")
    part.write_bytes(whole[:4096])
    os.replace(part, path)
    capsys.readouterr()
    again = native.build()
    assert again == path and "rebuilding" in capsys.readouterr().err
    assert again.read_bytes() == whole                # the same compiler, source and flags
    native.build()                                    # the rebuilt one is trusted again
    assert "rebuilding" not in capsys.readouterr().err
    # and it runs: loaded here for the first time, its predictions are PyTorch's
    est = _random_xhap(7)
    nat = native.NativeXHap.from_estimator(est, native.load_library(again))
    f, o = _inputs(5, 20, seed=4)
    ref = est.predict(f, o)
    assert np.abs(nat.predict(f, o) - ref).max() <= 1e-5 * max(1.0, np.abs(ref).max())


def test_a_window_that_is_not_finite_gives_nan_as_torch_does():
    """The kernel's SIMD exp clamps its argument (a NaN becomes finite there); the estimate of
    a window with a NaN is still NaN, as torch's, so that the Restorer holds the last force."""
    torch_est = load("xhap")
    nat = native.NativeXHap.from_estimator(torch_est)
    L = nat.window
    rng = np.random.default_rng(5)
    f = rng.normal(0, 0.3, (2, L, 3)).astype(np.float32)
    o = rng.normal(0, 0.01, (2, L, 6)).astype(np.float32)
    o[1, -1, 4] = np.nan
    for est in (torch_est, nat):
        out = est.predict(f, o)
        assert np.isfinite(out[0]).all() and not np.isfinite(out[1]).any()
        assert not np.isfinite(est.predict(f[1:], o[1:])).any()      # the one-window path
    nat.prepare(f[0], o[0, :-1])
    assert not np.isfinite(nat.finish(o[1, -1])).any()
    r = Restorer(nat, L)
    for t in range(L):
        r.step(f[0, t], o[0, t])
    bad = o[0, -1].copy()
    bad[2] = np.nan
    assert np.array_equal(r.step(None, bad), f[0, -1])               # the hold
    assert r.nonfinite == 1
