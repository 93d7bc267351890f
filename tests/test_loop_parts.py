"""The loop's parts against independent references: the deadband-coded backward stream against
the offline coder of xhap.codec, the acknowledgment's resend one round trip after a lost update,
the extrapolating command policy against a plain loop, the task outcomes against hand-made
arrays, and the closed-loop experiment's operating points, passivity and sentences."""

import numpy as np
import pytest
from test_loop import _Every  # the loss model of the loop's tests

from xhap.codec.stream import code, heartbeat_samples
from xhap.config import Config
from xhap.estimators.classical import ZeroOrderHold
from xhap.loop import run_loop, task
from xhap.loop.run import LoopRun

DUR = 6.0


def _cfg(**kw):
    return Config().replace(**{"data.duration_s": DUR, **kw})


class _Burst:
    """Loses the forward packets j with j % 10 < 6 (bursts of 6), no backward one."""

    snr_driven = False

    def lost_steps(self, steps, seed, stream, snr_db=None):
        s = np.arange(steps)
        return s[(s % 10 < 6)] if "forward" in stream else s[:0]


def test_deadband_in_the_loop_sends_what_the_offline_coder_sends():
    """Over a perfect link the coded loop's far side decides on its own force stream exactly
    as xhap.codec.code does (an independent implementation, batched over streams), and the
    operator is shown the last force sent."""
    cfg = _cfg()
    run = run_loop(cfg, "dyn_push", 1, ZeroOrderHold(), 20, lossless=True, codec="deadband")
    c = cfg.codec
    hb = heartbeat_samples(c.heartbeat_ms, 1000.0)
    f32 = run.force.astype(np.float32)
    ref = code(f32[None], np.zeros((1, run.t.size, 6), np.float32), ZeroOrderHold(), 20,
               c.k, c.a_n, hb)
    sent = run.sent_backward
    assert np.array_equal(sent, ref.sent[0])
    assert 0.02 < sent.mean() < 0.5                     # it codes: most ticks send nothing
    d, on = run.delay, (run.t >= run.meta["t_on_s"]) & (run.t < run.meta["t_off_s"])
    last = None
    for i in range(d, run.t.size):                     # the hold of the last force sent
        j = i - d
        if sent[j]:
            last = f32[j].astype(float)
        if on[i] and np.linalg.norm(last) < run.meta["device_max_force_n"]:
            assert np.allclose(run.felt[i], last, atol=1e-6), i


def test_ack_resends_a_lost_update_one_round_trip_later():
    """A lost packet that no later one supersedes within a round trip is sent again exactly
    one round trip after it left, flagged as a resend, and (the round trip, 4 ticks, not a
    multiple of the loss period, 3) the resend arrives; without the acknowledgment nothing is
    resent. Lost commands alone (no force packet lost) never cause a resend: the far side
    judges by the newest command it received, not the newest that could have come."""
    cfg = _cfg()
    loss = _Every(3, {"backward": 1, "forward": None})
    d_ms = 2.0
    runs = {a: run_loop(cfg, "dyn_push", 2, ZeroOrderHold(), 20, loss=loss, delay_ms=d_ms,
                        codec="deadband", ack=a) for a in (False, True)}
    rtt = 2 * int(d_ms)
    hits = arrived = 0
    for ack, run in runs.items():
        back = run.channel.back
        sent, lost = back.sent, back.lost
        for ts in np.flatnonzero(sent & lost):
            if ts < 20 or ts + rtt >= sent.size or sent[ts + 1:ts + rtt].any():
                continue
            if ack:
                assert sent[ts + rtt], ts           # resent (or superseded) at one RTT
                hits += int(back.resent[ts + rtt])
                arrived += int(back.resent[ts + rtt] and not lost[ts + rtt])
    assert hits > 5 and arrived > 0
    assert runs[False].channel.back.resent.sum() == 0
    fwd = run_loop(cfg, "dyn_push", 2, ZeroOrderHold(), 20, delay_ms=d_ms, codec="deadband",
                   ack=True, loss=_Every(3, {"backward": None, "forward": 1}))
    assert fwd.lost_forward.sum() > 100 and fwd.channel.back.resent.sum() == 0


def test_extrapolate_dead_reckons_lost_commands_for_its_horizon():
    cfg = _cfg(**{"loop.horizon_ms": 4.0})
    loss = _Burst()                                      # 6 of every 10 commands lost
    run = run_loop(cfg, "rb_inter", 1, ZeroOrderHold(), 20, loss=loss, command="extrapolate")
    n, d = run.t.size, run.delay
    q_prev, last = None, 0
    for i in range(n):
        j = i - d
        if j >= 0 and j % 10 >= 6:
            last = j
        age = min(max(j, 0) - last, 4)
        q = run.pos[last] + run.vel[last] * (age * 1e-3)
        if q_prev is not None:
            assert np.allclose(run.vel_remote[i], (q - q_prev) / 1e-3, atol=1e-9), i
        q_prev = q


def _fake(activity, force, contact, box=None):
    n = len(contact)
    t = np.arange(n) * 1e-3
    z = np.zeros((n, 3))
    return LoopRun(t, z, z, z, np.asarray(force, float), z, np.asarray(contact, np.int8),
                   np.zeros(n, bool), np.zeros(n, bool), 1,
                   {"activity": activity, "t_on_s": 0.0, "t_off_s": 10.0,
                    "device_max_force_n": 3.3}, box=box)


def test_task_outcomes_by_hand():
    n = 2000
    c = np.zeros(n)
    c[500:1500] = 1                                   # one hold of 1 s
    f0 = np.zeros((n, 3))
    f0[500:1500, 2] = 2.0
    f = f0.copy()
    f[900:1000, 2] = 2.5                              # 100 ms outside +-10 %
    h = task(_fake("rb_push_hold", f, c), _fake("rb_push_hold", f0, c))
    # the middle three fifths (700..1300) are judged: 100 of 600 ticks outside
    assert h["kind"] == "hold" and h["within_10pct"] == pytest.approx(500 / 600)
    box0, box = np.linspace(0, 0.02, n), np.linspace(0, 0.01, n)
    p = task(_fake("dyn_push", f, c, box), _fake("dyn_push", f0, c, box0))
    assert p["ratio"] == pytest.approx(0.5) and p["lossless_m"] == pytest.approx(0.02)
    taps0 = np.zeros(n)
    for s in (100, 400, 700, 1000):
        taps0[s:s + 20] = 1
    taps = taps0.copy()
    taps[700:720] = 0                                 # a strike missed
    taps[1300:1303] = 1                               # a 3 ms graze is no strike
    k = task(_fake("dyn_tap", f, taps), _fake("dyn_tap", f0, taps0))
    assert (k["strikes"], k["lossless"]) == (3, 4)


@pytest.mark.slow
def test_closed_loop_experiment_points_passivity_and_sentences():
    from xhap.experiments import Executor, Runtime, closed_loop
    from xhap.experiments.min_snr import Curve, MinSnrResult

    cfg = Config().replace(**{"experiments.estimators": ["zoh", "ridge"], "loop.duration_s": 3.0,
                              "loop.seeds": 1, "loop.activities": ["dyn_push"],
                              "loop.snr_below_db": [0.0, 6.0], "loop.delays_ms": [5.0],
                              "loop.passivities": ["none", "tdpa"]})
    T, mcs = cfg.restoration.headline, cfg.experiments.min_snr_mcs[0]
    own = {"zoh": 21.0, "ridge": 18.5}
    ms = MinSnrResult(tuple(Curve(mcs, "paper", n, (T,), (v,), (0.0,), ((v,),))
                            for n, v in own.items()))
    res = closed_loop.run(Runtime.create(cfg), Executor(1), {"min_snr": ms})
    assert res.snrs_db == (21.0, 18.5, 12.5)         # the hold's, the lowest, 6 dB below it
    assert len(res.rows) == 2 * 2 * 3                 # models x controls x points
    assert all(r.min_energy_j >= -1e-6 for r in res.rows if r.passivity == "tdpa")
    lost = {s: np.mean([r.lost_backward for r in res.rows if r.snr_db == s])
            for s in res.snrs_db}
    assert lost[21.0] < lost[18.5] < lost[12.5]       # lower SNR, more losses
    # the first sentence names the lowest transparency at the middle point, from the rows
    mid = [r for r in res.rows if r.snr_db == res.snr_mid_db and r.passivity == "none"]
    want = min(("zoh", "ridge"), key=lambda n: np.mean([r.rms_n for r in mid if r.model == n]))
    assert f"is {want}'s" in res.summary()[0]
    tau, k = closed_loop.kendall({"a": 1, "b": 2, "c": 3}, {"a": 3, "b": 2, "c": 1})
    assert (tau, k) == (-1.0, 3)


def test_raw_stream_restores_as_the_streaming_restorer():
    """The loop's receiver on the session's arrays shows what the streaming Restorer (ring
    buffers, the realtime path) shows, tick by tick: ridge, a third of the packets lost, a
    non-finite force among them, before and after the window fills."""
    from xhap.estimators.loading import load_for
    from xhap.handover import NONE, Handover
    from xhap.loop.backward import RawBackward
    from xhap.realtime.restorer import Restorer

    est, _ = load_for("ridge", None, None, "virtual")
    L = est.window or 20
    rng = np.random.default_rng(3)
    n = 400
    force = np.cumsum(rng.normal(0, 0.05, (n, 3)), axis=0)
    force[150] = np.nan                               # taken as lost by both
    ops = rng.normal(0, 0.01, (n, 6)).astype(np.float32)
    lost = rng.random(n) < 0.33
    lost[200:230] = lost[300:306] = True              # bursts deep enough to hand over
    for ho in (NONE, Handover(2, 3), Handover(0, 0)):
        est.handover = ho
        raw, ref = RawBackward(lost, est, L), Restorer(est, L)
        for j in range(n):
            shown, was_lost, _ = raw.step(j, force, ops[j])
            want = ref.step(None if lost[j] else force[j], ops[j])
            assert np.array_equal(np.asarray(shown, np.float32), want), (j, ho)
            assert was_lost == (lost[j] or j == 150)
            if j == 305:
                deep = want
        assert raw.estimated == ref.estimated > 50 and raw.zeros == ref.zeros > 0
    held = force[np.flatnonzero(~lost[:300])[-1]]            # the last force received
    assert np.array_equal(deep, np.float32(held))            # Handover(0, 0): the hold


def test_predictive_coding_in_the_loop_sends_what_the_offline_coder_sends():
    """Over a perfect link (5 ms each way) the far side's predictive coder, reading the
    operator's states one forward delay late, decides exactly as xhap.codec.code does on the
    run's own force stream with the operator's states shifted by that delay; the operator is
    shown the coder's display."""
    from xhap.estimators.loading import load_for

    cfg = _cfg()
    ridge, _ = load_for("ridge", None, None, "virtual")
    L = ridge.window
    run = run_loop(cfg, "dyn_push", 1, ridge, L, lossless=True, delay_ms=5.0,
                   codec="predictive", predictor=ridge)
    c, n, d = cfg.codec, run.t.size, run.delay
    ops = np.concatenate([run.pos, run.vel], axis=1).astype(np.float32)
    shifted = ops[np.maximum(np.arange(n) - d, 0)]
    from xhap.loop.backward import Plausible

    ref = code(run.force.astype(np.float32)[None], shifted[None],
               Plausible(ridge, cfg.data.max_force_n), L, c.k, c.a_n,
               heartbeat_samples(c.heartbeat_ms, 1000.0))
    assert np.array_equal(run.sent_backward, ref.sent[0])
    assert run.sent_backward.mean() < 0.5
    shown = run.channel.shown[d:]
    assert np.allclose(shown, ref.displayed[0, :n - d], atol=1e-6)
    assert np.abs(shown).max() <= cfg.data.max_force_n          # nothing runs away


def test_plausible_holds_a_runaway_estimate():
    from xhap.loop.backward import Plausible

    class Wild:
        window = None

        def predict(self, f, o):
            return np.array([[1e12, 0, 0], [0.5, 0, 0], [np.nan, 0, 0]], np.float32)

    f = np.zeros((3, 4, 3), np.float32)
    f[:, -1] = [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    out = Plausible(Wild(), 100.0).predict(f, np.zeros((3, 4, 6), np.float32))
    assert out.tolist() == [[1, 2, 3], [0.5, 0, 0], [7, 8, 9]]


def test_cli_coded_loop_and_its_errors(tmp_path):
    import json
    import subprocess
    import sys

    def xhap(*a):
        return subprocess.run([sys.executable, "-m", "xhap", *a], capture_output=True,
                              text=True)

    r = xhap("loop", "run", "--duration-s", "4", "--model", "zoh", "--snr-db", "14",
             "--codec", "deadband", "--ack", "--command", "extrapolate", "--json")
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert (res["codec"], res["ack"], res["command"]) == ("deadband", True, "extrapolate")
    assert res["packets"]["sent"] < res["packets"]["sent_forward"]      # it codes
    assert res["task"]["kind"] == "push" and "within_10pct" not in res["task"]
    for args, msg in ((["--ack"], "needs --codec"), (["--passivity", "nope"], "loop.passivity"),
                      (["--command", "nope"], "loop.command")):
        bad = xhap("loop", "run", "--duration-s", "4", *args)
        assert bad.returncode == 2 and msg in bad.stderr and "Traceback" not in bad.stderr
    g = xhap("data", "generate", "--out", str(tmp_path / "d"), "--activities", "dyn_tap",
             "--repetitions", "1", "--duration-s", "3")
    assert g.returncode == 0, g.stderr
    trace = next((tmp_path / "d").glob("*.npz"))
    bad = xhap("codec", "run", str(trace), "--model", "predictive", "--predictor", "linear",
               "--backend", "nope")
    assert bad.returncode == 2 and "unknown backend" in bad.stderr
    ok = xhap("codec", "run", str(trace), "--model", "predictive", "--predictor", "linear",
              "--backend", "auto", "--json")
    assert ok.returncode == 0 and json.loads(ok.stdout)["backend"] == "auto", ok.stderr


def _row(model, seed, rms, gen=0.0, passivity="none", snr=10.0, delay=5.0):
    from xhap.experiments.closed_loop import FIELDS, Row

    vals = {f: 0.0 for f in FIELDS}
    vals.update(rms_n=rms, generated_beyond_j=gen, jnd_inside=0.9)
    return Row(model, "dyn_push", seed, snr, delay, passivity, **vals)


def test_closed_loop_sentences_from_hand_made_rows():
    """The sentences name what the numbers say: the lowest transparency, Kendall's tau against
    an open-loop ranking (here reversed: -1), the hold and the best apart beyond their seed
    spreads (means 0.10 and 0.02, spreads 0.01: apart in RMS; generated energy equal: not)."""
    from xhap.experiments.closed_loop import ClosedLoopResult

    rows = (_row("zoh", 0, 0.09), _row("zoh", 1, 0.11), _row("xhap", 0, 0.01),
            _row("xhap", 1, 0.03), _row("ridge", 0, 0.05), _row("ridge", 1, 0.05))
    res = ClosedLoopResult(("zoh", "xhap", "ridge"), ("dyn_push",), 2, (10.0,), (5.0,),
                           ("none",), 10.0, 5.0, 10.0, rows,
                           {"minimum SNR": {"zoh": 1.0, "ridge": 2.0, "xhap": 3.0}})
    out = res.summary()
    assert out[0].startswith("In the loop the lowest transparency RMS") and "xhap's (0.0200 N)" \
        in out[0]
    assert "Kendall's tau is -1.00" in out[1]
    assert "in 1 of 2 (operating point, metric) pairs" in out[2]
    assert res.cell("zoh", 10.0, 5.0, "none", "rms_n") == pytest.approx((0.10, 0.01))


def test_task_outcomes_with_nothing_to_compare():
    """No hold in the lossless loop, a box that stayed: None, not a perfect score; and the
    experiment's score falls with the deviation either way."""
    from xhap.experiments.closed_loop import _task_score

    n = 500
    c, f = np.zeros(n), np.zeros((n, 3))
    assert task(_fake("rb_push_hold", f, c), _fake("rb_push_hold", f, c))["within_10pct"] is None
    box = np.zeros(n)
    p = task(_fake("dyn_push", f, c, box + np.linspace(0, 0.01, n)), _fake("dyn_push", f, c, box))
    assert p["ratio"] is None and np.isnan(_task_score(p))
    for r in (0.5, 1.5):
        assert _task_score({"kind": "push", "ratio": r}) == pytest.approx(0.5)
    assert _task_score({"kind": "taps", "strikes": 6, "lossless": 4}) == pytest.approx(0.5)
