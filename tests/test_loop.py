"""The loop closed over the link: a perfect link reproduces the built-in sessions bit for bit,
each direction's losses act as documented (checked by plain loops over the logged arrays), and
the channel energy is the documented sum."""

import json
import subprocess
import sys

import numpy as np
import pytest

from xhap.activities import ACTIVITIES
from xhap.config import Config
from xhap.estimators.classical import ZeroOrderHold
from xhap.loop import compare, run_loop
from xhap.traces.dataset import _one

DUR = 6.0


def _cfg(world="virtual", profile="stiff-contact", **kw):
    return Config().replace(**{"data.world": world, "data.profile": profile,
                               "data.duration_s": DUR, **kw})


def _builtin(cfg, activity, rep):
    d = cfg.data
    return _one((activity, rep, cfg.seed, d.duration_s, d.world, d.device, d.profile))


def _same(run, tr):
    return (np.array_equal(run.pos, tr.pos) and np.array_equal(run.vel, tr.vel)
            and np.array_equal(run.force, tr.force) and np.array_equal(run.contact, tr.contact))


def test_a_link_that_loses_nothing_is_the_builtin_session():
    cfg = _cfg()
    tr = _builtin(cfg, "dyn_push", 3)
    runs = [run_loop(cfg, "dyn_push", 3, ZeroOrderHold(), 20, lossless=lossless)
            for lossless in (True, False)]           # the perfect channel and the link
    assert all(_same(run, tr) for run in runs)
    assert np.array_equal(runs[0].felt, runs[1].felt)   # what the hand felt, to the bit
    assert np.abs(runs[0].felt).max() > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("world,profile", [("virtual", "stiff-contact"),
                                           ("virtual", "light-contact"), ("robot", "-")])
def test_perfect_link_invariant_every_activity(world, profile):
    cfg = _cfg(world, profile if world == "virtual" else "stiff-contact")
    for a in ACTIVITIES:
        tr = _builtin(cfg, a, 1)
        assert _same(run_loop(cfg, a, 1, ZeroOrderHold(), 20), tr), (world, profile, a)


class _Every:
    """A loss model losing every k-th packet from ``offset`` (its own per stream; None: none
    of that direction)."""

    snr_driven = False

    def __init__(self, k, offsets):
        self.k, self.offsets = k, offsets

    def lost_steps(self, steps, seed, stream, snr_db=None):
        off = self.offsets["backward" if "backward" in stream else "forward"]
        if off is None:
            return np.zeros(0, np.int64)
        return np.arange(off, steps, self.k, dtype=np.int64)


def test_losses_act_as_documented_each_way():
    """Backward: a lost packet's force is the receiver's (the hold: the force shown one tick
    before), saturated, zero while the motors are off. Forward: the far side acts on the last
    command received, so its velocity is the operator's of that tick. Checked by plain loops
    over the logged arrays; the two directions draw their own losses."""
    cfg = _cfg()
    run = run_loop(cfg, "rb_inter", 2, ZeroOrderHold(), 20,
                   loss=_Every(7, {"backward": 3, "forward": 5}))
    n, d = run.t.size, run.delay
    lost_b = np.zeros(n, bool)
    lost_b[d + 3::7] = True                          # packet j lost, due at tick j + d
    assert np.array_equal(run.lost_backward, lost_b)
    last, prev, want_v = 0, 0, np.zeros((n, 3))
    for i in range(n):
        j = i - d
        if j >= 0 and not (j >= 5 and (j - 5) % 7 == 0):
            last = j
        want_v[i] = (run.pos[last] - run.pos[prev]) / 1e-3      # the held command's motion
        prev = last
    assert np.allclose(run.vel_remote, want_v, rtol=1e-12, atol=1e-12)
    assert (run.vel_remote[run.lost_forward] == 0).all()         # a held command stands
    fmax = run.meta["device_max_force_n"]
    on = (run.t >= run.meta["t_on_s"]) & (run.t < run.meta["t_off_s"])
    shown_prev, filled = None, False
    for i in range(d, n):
        j = i - d
        if lost_b[i]:                                # the hold, or zero before L arrivals
            shown = shown_prev if filled else np.zeros(3)
        else:
            shown = run.force[j]
            filled = filled or j >= 19
        norm = np.linalg.norm(shown)
        want = shown * (fmax / norm if norm > fmax else 1.0) if on[i] else np.zeros(3)
        assert np.allclose(run.felt[i], want, rtol=1e-6, atol=1e-6), i
        shown_prev = np.asarray(shown, np.float32).astype(np.float64)


def test_channel_energy_is_the_documented_sum():
    cfg = _cfg()
    run = run_loop(cfg, "dyn_tap", 0, ZeroOrderHold(), 20, loss=_Every(5, {"backward": 1,
                                                                            "forward": 2}))
    dt, e, want = 1e-3, run.channel_energy_j, 0.0
    for i in range(run.t.size):          # each port as sampled at the start of its tick
        f_port = run.force[i - 1] if i else np.zeros(3)
        v_port = run.vel[i - 1] if i else np.zeros(3)
        want += (f_port @ run.vel_remote[i] - run.felt[i] @ v_port) * dt
        if i % 997 == 0:
            assert e[i] == pytest.approx(want, rel=1e-9, abs=1e-12)
    m = compare(run, run_loop(cfg, "dyn_tap", 0, None, 20, lossless=True))
    assert m["energy"]["generated_j"] == pytest.approx(max(0.0, -e.min()))
    assert m["packets"]["lost_backward"] == int(run.lost_backward.sum()) > 0
    assert m["lossless"]["transparency"]["rms_n"] == 0.0      # a perfect link shows it all
    assert 0.0 <= m["jnd_inside"] <= 1.0
    # losses change what the human does: the trajectory leaves the built-in one
    assert not np.array_equal(run.pos, _builtin(cfg, "dyn_tap", 0).pos)


def test_cli_loop_run_json_and_npz(tmp_path):
    out = tmp_path / "run.npz"
    r = subprocess.run([sys.executable, "-m", "xhap", "loop", "run", "--duration-s", "5",
                        "--model", "zoh", "--snr-db", "10", "--out", str(out), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    for k in ("energy", "transparency", "jnd_inside", "packets", "contact_losses", "lossless"):
        assert k in res
    z = np.load(out)
    for k in ("t", "pos", "vel", "force_felt", "force_rendered", "vel_remote", "lost_backward",
              "lost_forward", "channel_energy_j"):
        assert k in z.files
    dt = 1e-3
    e = np.cumsum(((z["force_rendered"] * z["vel_remote"]).sum(1)
                   - (z["force_felt"] * z["vel"]).sum(1)) * dt)
    assert np.allclose(e, z["channel_energy_j"])
    assert res["packets"]["lost_backward"] == int(z["lost_backward"].sum())
    bad = subprocess.run([sys.executable, "-m", "xhap", "loop", "run", "--activity", "nope"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "unknown activity" in bad.stderr


class _Amplifier:
    """A receiver that shows 1.5 x the last force: a loop made active on purpose."""

    window = None

    def predict(self, force, operator):
        return 1.5 * force[:, -1]


@pytest.mark.parametrize("activity", ["dyn_push", "rb_inter"])
def test_tdpa_keeps_the_channel_passive_at_every_tick(activity):
    """Losses on both channels (every 3rd / 4th packet), 10 ms each way, an amplifying
    receiver: without control the channel generates energy; with TDPA the energy recomputed
    from the per-tick arrays never goes below zero, and each side's knowledge of the other's
    input energy is the value of the last packet it received: never more than the truth."""
    cfg = _cfg()
    loss = _Every(3, {"backward": 1, "forward": 2})
    free = run_loop(cfg, activity, 3, _Amplifier(), 20, loss=loss, delay_ms=10.0)
    assert free.channel_energy_j.min() < -1e-3                 # the loop is active
    run = run_loop(cfg, activity, 3, _Amplifier(), 20, loss=loss, delay_ms=10.0,
                   passivity="tdpa")
    z = run.arrays()
    e = np.cumsum(((z["force_rendered"] * z["vel_remote"]).sum(1)
                   - (z["force_felt"] * z["vel"]).sum(1)) * 1e-3)
    assert e.min() >= -1e-6 and np.allclose(e, z["channel_energy_j"])
    ch, d = run.channel, run.delay
    ctl = ch.ctl
    assert ctl.damped_op.any() and ctl.damped_r.any()
    # the operator's view of the remote's input energy: packet j = i - d if it arrived, else
    # the last that did; never above the truth one delay earlier, never decreasing
    want, last = np.zeros(run.t.size), 0.0
    for i in range(run.t.size):
        j = i - d
        if j >= 0 and not ch.lost_b[j]:
            last = ctl.r_in_sent[j]
        want[i] = last
    assert np.array_equal(ctl.recv_r_in_log, want)
    assert (np.diff(ctl.recv_r_in_log) >= 0).all() and (np.diff(ctl.recv_op_in_log) >= 0).all()
