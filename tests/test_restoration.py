"""Algorithm 2: a hand-worked example, the batched engine against the plain loop, and
properties (oracle, zero-order hold on a constant trace, effective PLR <= raw PLR)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xhap.estimators.classical import ZeroOrderHold
from xhap.restoration import Stream, StreamRestorer, restore_batched, restore_loop


class Affine:
    """Deterministic, batch-independent test estimator: a mix of the window and the operator."""

    name = "affine"

    def predict(self, force, operator):
        f = np.asarray(force, np.float64)
        o = np.asarray(operator, np.float64)
        return (0.6 * f[:, -1] + 0.4 * f.mean(1) + 0.05 * o[:, -1, :3]).astype(np.float32)


class Oracle:
    """Knows the truth: returns force[t] for the window that ends at t-1."""

    def __init__(self, force, L):
        self.force, self.L = force, L
        self.lookup = {}

    def predict(self, force, operator):
        # identify t from the operator window, whose last row is operator[t] (row index t)
        t = np.asarray(operator)[:, -1, 0].astype(int)
        return self.force[t].astype(np.float32)


def _signal(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    force = np.stack([np.sin(t / 7.0), np.cos(t / 11.0), 0.3 * np.sin(t / 3.0)], 1)
    force += 0.02 * rng.normal(size=force.shape)
    op = rng.normal(size=(n, 6)) * 0.1
    return force, op


def test_hand_worked_example():
    # L = 2, T = 0.1, ZOH. force x-axis: 1, 2, 3, 3, 3, 10; y = z = 0
    f = np.zeros((6, 3))
    f[:, 0] = [1, 2, 3, 3, 3, 10]
    op = np.zeros((6, 6))
    lost = np.array([True, False, False, True, False, True])
    # i=0 lost before the buffer fills: push 0, lost=1
    # i=1, 2 received: buffer [2, 3], filled
    # i=3 lost: ZOH -> 3, error 0 <= 0.1: restored, push 3
    # i=4 received; i=5 lost: ZOH -> 3, error mean(|3-10|, 0, 0) = 2.33 > 0.1: push 0
    r = restore_loop(f, op, lost, ZeroOrderHold(), 2, 0.1, "paper")
    assert (r.total, r.lost, r.restored) == (6, 3, 1)
    assert r.effective_plr == pytest.approx(2 / 6) and r.restoration_rate == pytest.approx(1 / 3)
    assert r.stream[:, 0].tolist() == [0, 2, 3, 3, 3, 0]
    d = restore_loop(f, op, lost, ZeroOrderHold(), 2, 0.1, "deployable")
    assert d.stream[:, 0].tolist() == [0, 2, 3, 3, 3, 3] and d.restored == 1


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), p=st.sampled_from([0.01, 0.05, 0.2, 0.6]),
       L=st.sampled_from([1, 3, 8]), mode=st.sampled_from(["paper", "deployable"]),
       burst=st.sampled_from([1, 4]))
def test_batched_equals_loop(seed, p, L, mode, burst):
    n = 400
    force, op = _signal(n, seed)
    rng = np.random.default_rng(seed)
    onset = rng.random(n) < p / burst
    lost = np.zeros(n, bool)
    for d in range(burst):
        lost[d:] |= onset[:n - d]
    est = Affine()
    thresholds = [0.02, 0.1]
    _, restored, streams = restore_batched(force, op, np.flatnonzero(lost), n, est, L,
                                           thresholds, mode, return_stream=True)
    for t, T in enumerate(thresholds):
        ref = restore_loop(force, op, lost, est, L, T, mode)
        assert restored[t] == ref.restored
        assert np.allclose(streams[t], ref.stream, atol=1e-6)


def test_cache_gives_the_same_answer():
    force, op = _signal(600, 3)
    stream = Stream([(force, op), (force[:300] * 0.5, op[:300])])
    lost = np.flatnonzero(np.random.default_rng(1).random(2700) < 0.1)   # > 1 pass
    a = StreamRestorer(Affine(), stream, 5, use_cache=True).count(lost, [0.05, 0.2])
    b = StreamRestorer(Affine(), stream, 5, use_cache=False).count(lost, [0.05, 0.2])
    assert a[0] == b[0] == lost.size and np.array_equal(a[1], b[1])


def test_stream_split_passes_and_segments():
    s = Stream([(np.zeros((5, 3)), np.zeros((5, 6))), (np.zeros((3, 3)), np.zeros((3, 6)))])
    parts = s.split(np.array([0, 4, 5, 7, 8, 13, 15]))
    assert {k: v.tolist() for k, v in parts.items()} == {
        (0, 0): [0, 4], (0, 1): [0, 2], (1, 0): [0], (1, 1): [0, 2]}


def test_oracle_restores_all_but_the_unfilled():
    n, L = 300, 6
    force, _ = _signal(n)
    op = np.zeros((n, 6))
    op[:, 0] = np.arange(n)          # lets the oracle know t
    lost = np.random.default_rng(2).random(n) < 0.3
    lost[:3] = True
    r = restore_loop(force, op, lost, Oracle(force, L), L, 1e-6, "paper")
    ok = np.flatnonzero(~lost[L - 1:])
    s_star = L - 1 + ok[0]
    early = int(lost[:s_star].sum())
    assert r.restored == r.lost - early and early >= 3
    _, rb = restore_batched(force, op, np.flatnonzero(lost), n, Oracle(force, L), L, [1e-6])
    assert rb[0] == r.restored


def test_zoh_on_constant_trace_restores_everything():
    n = 500
    force = np.tile([0.4, -1.2, 2.0], (n, 1))
    op = np.zeros((n, 6))
    lost = np.random.default_rng(4).random(n) < 0.4
    lost[:30] = False
    r = restore_loop(force, op, lost, ZeroOrderHold(), 10, 1e-6, "paper")  # float32 estimates
    assert r.restored == r.lost and r.effective_plr == 0.0


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), p=st.floats(0.0, 0.5))
def test_effective_plr_not_above_raw(seed, p):
    force, op = _signal(300, seed)
    lost = np.random.default_rng(seed).random(300) < p
    r = restore_loop(force, op, lost, Affine(), 4, 0.05, "paper")
    assert r.effective_plr <= lost.mean() + 1e-12
    assert 0 <= r.restoration_rate <= 1


def test_horizon_metric_equals_a_naive_per_burst_loop():
    """The h-th step of the rollout is what Algorithm 2 (deployable) renders for the h-th sample
    of a burst, computed by the reference loop one burst at a time."""
    from xhap.estimators import load
    from xhap.evaluation import horizon, rollout
    from xhap.traces.dataset import _one
    from xhap.windows import WindowSet

    tr = _one(("rb_tap", 0, 4, 8.0)).slice(2000, 5000)
    for name in ("linear", "ridge"):
        est = load(name, world="robot")
        L, H = 20, 12
        ws = WindowSet([tr], L, H, stride=250)
        xt, xo, y = ws.gather(np.arange(len(ws)))
        got = rollout(est, xt, xo, H)
        f, o = tr.force.astype(np.float32), tr.operator.astype(np.float32)
        for b, k in enumerate(ws.local):
            t0 = L + int(k)                         # the first lost sample of this burst
            lost = np.zeros(len(f), bool)
            lost[t0:t0 + H] = True
            ref = restore_loop(f, o, lost, est, L, 0.1, "deployable").stream[t0:t0 + H]
            assert np.allclose(got[b], ref, atol=1e-5), (name, b)
        h = horizon(est, [tr], L, steps=(1, 5, 12), stride=250)
        e = np.abs(got[:, [0, 4, 11]].astype(np.float64) - y[:, [0, 4, 11]]).mean(axis=2)
        assert np.allclose(h["restoration_01"], (e <= 0.1).mean(axis=0))
        assert h["steps"] == [1, 5, 12] and set(h["per_activity"]) == {"rb_tap"}
