"""The hand-over in a burst: its weights in closed form, a hand-worked burst, every restoring
path against a naive loop written here (the receiver's own rollout, then the blend toward the
hold), and the choice on the selection split: the crossover of a synthetic receiver, and never
below the hold at any horizon (checked by counting here)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xhap.config import Config
from xhap.errors import ConfigError
from xhap.estimators.loading import load_for
from xhap.handover import NONE, Handover, choose
from xhap.realtime import Restorer
from xhap.restoration import restore_batched, restore_loop


class Plus1:
    """The last force plus 1 N on x: a receiver that runs away in a burst."""

    def predict(self, force, operator):
        out = np.array(force, np.float32)[:, -1].copy()
        out[:, 0] += 1.0
        return out


class Affine:
    def predict(self, force, operator):
        f = np.asarray(force, np.float64)
        o = np.asarray(operator, np.float64)
        return (0.9 * f[:, -1] + 0.1 * f.mean(1) + 0.05 * o[:, -1, :3]).astype(np.float32)


def _naive(force, op, lost, est, L, n, m):
    """Deployable restoration by hand: the window holds what arrived or the receiver's own
    estimate; what is shown at the k-th loss of a run is the estimate for k <= n, then moves
    linearly to the last force received over m losses (m = 0: at once)."""
    win, shown, k, hold, filled = [], np.zeros_like(force, np.float64), 0, None, False
    for i in range(len(force)):
        if not lost[i]:
            win.append(np.float32(force[i]))
            shown[i], k, hold = np.float32(force[i]), 0, np.float32(force[i])
            filled |= len(win) >= L         # a packet that finds L values before it, or more
            continue
        k += 1
        if not filled:                      # zero until the window has filled
            win.append(np.zeros(3, np.float32))
            continue
        e = est.predict(np.array(win[-L:], np.float32)[None],
                        op[i - L + 1:i + 1][None].astype(np.float32))[0]
        win.append(e)
        if n is None or k <= n:
            shown[i] = e
        elif m == 0 or k - n >= m:
            shown[i] = hold
        else:
            w = (k - n) / m
            shown[i] = ((1 - w) * e.astype(np.float64) + w * hold.astype(np.float64)).astype(
                np.float32)
    return shown


def test_weights_in_closed_form():
    assert Handover(3, 4).weight(np.arange(1, 10)).tolist() == [0, 0, 0, .25, .5, .75, 1, 1, 1]
    assert Handover(2, 0).weight([1, 2, 3, 9]).tolist() == [0, 0, 1, 1]
    assert NONE.weight([1, 100]).tolist() == [0, 0]
    p, h = np.float32([[2, 2, 2]]), np.float32([[1, 1, 1]])
    assert np.array_equal(Handover(1, 2).show(p, h, np.array([2])), [[1.5, 1.5, 1.5]])
    for bad in ((-1, 0), (1.5, 0), (1, -2)):
        with pytest.raises(ValueError):
            Handover(*bad)


def test_hand_worked_burst():
    """L = 2; forces 1, 1, 1 received, then 5 lost. The runaway receiver estimates 2, 3, 4, 5,
    6 from its own window; after 2 losses the display moves to the hold (1 N) over 2: 2, 3,
    2.5, 1, 1. The window keeps the estimates (else the third estimate would read 3, 2.5)."""
    f = np.zeros((8, 3))
    f[:, 0] = [1, 1, 1, 5, 5, 5, 5, 5]
    lost = np.array([0, 0, 0, 1, 1, 1, 1, 1], bool)
    r = restore_loop(f, np.zeros((8, 6)), lost, Plus1(), 2, 100.0, "deployable",
                     handover=Handover(2, 2))
    assert r.stream[:, 0].tolist() == [1, 1, 1, 2, 3, 2.5, 1, 1]
    # the truth is 5 N on x: off by 3, 2, 2.5, 4, 4 N, the axis means 1, 0.67, 0.83, 1.33:
    # at 0.9 N the second estimate and the blend are restored
    r = restore_loop(f, np.zeros((8, 6)), lost, Plus1(), 2, 0.9, "deployable",
                     handover=Handover(2, 2))
    assert r.restored == 2
    f[3:, 0] = 1
    r = restore_loop(f, np.zeros((8, 6)), lost, Plus1(), 2, 0.1, "paper", handover=Handover(0))
    assert r.restored == 5 and r.stream[:, 0].tolist() == [1] * 8      # the hold itself


def _signal(n, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    force = np.stack([np.sin(t / 7.0), np.cos(t / 11.0), 0.3 * np.sin(t / 3.0)], 1)
    force += 0.02 * rng.normal(size=force.shape)
    return force.astype(np.float32), (rng.normal(size=(n, 6)) * 0.1).astype(np.float32)


def _bursts(n, seed, p=0.05, longest=15):
    rng = np.random.default_rng(seed)
    lost = np.zeros(n, bool)
    for s in np.flatnonzero(rng.random(n) < p):
        lost[s:s + rng.integers(1, longest + 1)] = True
    return lost


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), L=st.sampled_from([1, 4, 8]),
       ho=st.sampled_from([(None, 0), (0, 0), (1, 0), (3, 0), (2, 3), (0, 4)]))
def test_every_path_equals_the_naive_loop(seed, L, ho):
    n = 500
    force, op = _signal(n, seed)
    lost = _bursts(n, seed)
    h = Handover(*ho)
    want = _naive(force, op, lost, Affine(), L, *ho)
    ref = restore_loop(force, op, lost, Affine(), L, 0.05, "deployable", handover=h)
    assert np.array_equal(ref.stream.astype(np.float32), want.astype(np.float32))
    _, restored, streams = restore_batched(force, op, np.flatnonzero(lost), n, Affine(), L,
                                           [0.05, 0.2], "deployable", return_stream=True,
                                           **({} if h is NONE else {"handover": h}))
    assert np.array_equal(streams[0].astype(np.float32), want.astype(np.float32))
    err = np.abs(want.astype(np.float64) - force).mean(1)
    early = np.ones(n, bool)                 # losses before the window filled: never restored
    early[np.flatnonzero(~lost & (np.arange(n) >= L - 1))[0]:] = False
    assert restored.tolist() == [int(((err <= T) & ~early)[lost].sum()) for T in (0.05, 0.2)]
    r = Restorer(Affine(), L, handover=h)
    got = np.array([r.step(None if lost[i] else force[i], op[i]) for i in range(n)])
    assert np.array_equal(got, want.astype(np.float32))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), mode=st.sampled_from(["paper", "deployable"]),
       ho=st.sampled_from([(0, 0), (2, 0), (1, 3)]))
def test_engine_equals_the_reference_loop(seed, mode, ho):
    n = 400
    force, op = _signal(n, seed)
    lost = _bursts(n, seed, 0.08, 8)
    h = Handover(*ho)
    _, restored, streams = restore_batched(force, op, np.flatnonzero(lost), n, Affine(), 5,
                                           [0.02, 0.1], mode, return_stream=True, handover=h)
    for t, T in enumerate((0.02, 0.1)):
        ref = restore_loop(force, op, lost, Affine(), 5, T, mode, handover=h)
        assert restored[t] == ref.restored
        assert np.allclose(streams[t], ref.stream, atol=1e-6)


def test_choose_finds_the_crossover():
    """A receiver exact for 8 losses and 1 N off after; the hold within 0.05 N for 15
    (its error grows 0.01 N a loss on x, 0.0033 N on the axis mean): the best is n = 8, m = 0
    (any blend at loss 9 is off by more than the threshold)."""
    N, H = 40, 30
    hold = np.zeros((N, 3), np.float32)
    y = np.zeros((N, H, 3))
    y[:, :, 0] = 0.01 * np.arange(1, H + 1)
    pred = y.astype(np.float32).copy()
    pred[:, 8:, 0] += 1.0
    c, rec = choose(pred, hold, y, 0.05)
    assert c == Handover(8, 0)
    assert rec["restored"] == [1.0] * 15 + [0.0] * 15
    assert rec["receiver"][:9] == [1.0] * 8 + [0.0] and rec["hold"][14:16] == [1.0, 0.0]
    c, _ = choose(y.astype(np.float32), hold, y, 0.05)      # never worse: never handed over
    assert c == NONE


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_the_choice_is_never_below_the_hold(seed):
    rng = np.random.default_rng(seed)
    N, H = 60, 25
    y = np.cumsum(rng.normal(0, 0.02, (N, H, 3)), axis=1)
    hold = np.zeros((N, 3), np.float32)
    drift = rng.uniform(0, 0.05)
    pred = (y + rng.normal(0, 0.01, y.shape) + drift * np.arange(H)[None, :, None] *
            rng.choice([-1, 1], (N, 1, 3))).astype(np.float32)
    c, rec = choose(pred, hold, y, 0.05)
    shown = c.show(pred, np.broadcast_to(hold[:, None], pred.shape), np.arange(1, H + 1)[None])
    for h in range(H):            # counted here, one horizon at a time
        ok = sum(np.abs(shown[i, h].astype(np.float64) - y[i, h]).mean() <= 0.05
                 for i in range(N))
        hold_ok = sum(np.abs(y[i, h]).mean() <= 0.05 for i in range(N))
        assert ok >= hold_ok and rec["restored"][h] == ok / N


def test_the_setting_reaches_the_receiver():
    with pytest.raises(ConfigError, match="restoration.handover"):
        Config().replace(**{"restoration.handover": "soon"})
    assert load_for("ridge", handover="none")[0].handover == NONE
    assert load_for("ridge", handover="7", blend=3)[0].handover == Handover(7, 3)
    est, notes = load_for("ridge")                       # auto: the shipped manifest's
    assert est.handover == Handover.from_dict(est.manifest["handover"]) and not notes
    assert est.handover.active
    est, _ = load_for("linear", world="virtual")         # no weights: the world's table
    assert est.handover.active


def test_a_folder_without_a_choice_warns(tmp_path):
    est, notes = load_for("linear", weights_dir=str(tmp_path))
    assert est.handover == NONE and "no hand-over chosen" in notes[0]


def test_scores_are_cached_per_hand_over():
    from xhap.score_cache import receiver_hash

    est = load_for("ridge", handover="none")[0]
    plain = receiver_hash(est)
    est.handover = Handover(3, 2)
    assert receiver_hash(est) != plain
    est.handover = Handover(3, 0)
    assert receiver_hash(est) not in (plain, receiver_hash(load_for("ridge", handover="3",
                                                                     blend=2)[0]))
