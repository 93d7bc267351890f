"""Wire format, the receiver under fuzzing, and the loopback demo (ends by itself)."""

import socket
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xhap.estimators.classical import ZeroOrderHold
from xhap.link.gilbert_elliott import gilbert_elliott
from xhap.realtime import wire
from xhap.realtime.teleop import Receiver, demo, operate


@pytest.fixture(scope="module")
def push():
    """One simulated 6 s push session (shared: simulating it is the costly part)."""
    from xhap.traces.dataset import _one

    return _one(("dyn_push", 0, 3, 6.0))


def hold(arrived: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Zero-order hold: at every tick the value of the last arrival at or before it (tick 0
    arrives)."""
    assert arrived[0]
    last = np.maximum.accumulate(np.where(arrived, np.arange(arrived.size), 0))
    return values[last]


def documented_display(first, operator, predictor, restorer, L, heartbeat, arrived, values,
                       packets, keepalive):
    """The coded receiver of :mod:`xhap.codec.stream`'s docstring, one stream, as a plain loop:
    a packet that arrives is displayed; otherwise the predictor's estimate from the last L
    displayed values, the restorer's instead (None: the predictor) from the tick it knows of a
    loss (a sequence gap on an arrival, or nothing for more than ``heartbeat`` ticks) until a
    packet arrives; a keep-alive, or an arrival after a gap, restarts the window flat at its
    value; a non-finite estimate is replaced by the hold. Returns (display [T, 3], the ticks
    where it learns of a loss [T])."""
    T = arrived.size
    shown = np.zeros((T, 3), np.float32)
    shown[:L] = first
    detected = np.zeros(T, bool)
    win = [np.asarray(x, np.float32) for x in first]
    got, seq, knows = L - 1, L - 1, False
    for t in range(L, T):
        if arrived[t]:
            gap = packets[t] > seq + 1
            detected[t] = gap and not knows
            knows = False
            v = np.asarray(values[t], np.float32)
            shown[t] = v
            win = [v] * L if (gap or keepalive[t]) else win[1:] + [v]
            got, seq = t, packets[t]
            continue
        overdue = t - got > heartbeat
        detected[t] = overdue and not knows
        knows = knows or overdue
        who = restorer if (knows and restorer is not None) else predictor
        est = np.asarray(who.predict(np.stack(win)[None], operator[None, t - L + 1:t + 1])[0],
                         np.float32)
        if not np.isfinite(est).all():
            est = win[-1]
        shown[t] = est
        win = win[1:] + [est]
    return shown, detected


def deadband_sender(force: np.ndarray, L: int, k: float, a: float, heartbeat: int):
    """Plain deadband coding (the sender with the hold as predictor): the first L samples,
    then F[t] whenever |F[t] - F[last sent]| > k |F[last sent]| + a, else a keep-alive once
    ``heartbeat`` samples have passed since the last packet. (sent, keep-alive) [T]."""
    T = force.shape[0]
    sent, keep = np.zeros(T, bool), np.zeros(T, bool)
    sent[:L] = True
    last, p = L - 1, force[L - 1]
    for t in range(L, T):
        d = force[t] - p
        upd = np.sqrt(np.sum(d * d)) > k * np.sqrt(np.sum(p * p)) + a
        ka = not upd and t - last >= heartbeat
        if upd or ka:
            sent[t], keep[t], last, p = True, ka, t, force[t]
    return sent, keep


def test_wire_round_trip_and_size():
    import struct
    import zlib

    b = wire.encode(123456, 987654321, (0.5, -1.25, 3.0))
    assert len(b) == 32 == wire.SIZE            # 256 bits
    # the documented layout, big-endian: magic "HX", version 1, flags 0, seq, timestamp,
    # force as float32, CRC-32 of bytes 0..27
    assert b[:4] == b"HX\x01\x00" and struct.unpack(">IQfff", b[4:28]) == (
        123456, 987654321, 0.5, -1.25, 3.0)
    assert struct.unpack(">I", b[28:])[0] == zlib.crc32(b[:28])
    assert wire.decode(b) == (123456, 987654321, (0.5, -1.25, 3.0))
    bad = bytearray(b)
    bad[20] ^= 0xFF
    for junk in (bytes(bad), b[:31], b + b"\x00", b"", b"\x00" * 32):
        try:
            wire.decode(junk)
            raise AssertionError("accepted a bad packet")
        except wire.BadPacket:
            pass


@settings(max_examples=50, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=80),
                          st.tuples(st.integers(0, 400), st.integers(0, 300))), max_size=400))
def test_receiver_accounts_for_every_datagram(items):
    """Against a naive model of the rules: the first valid arrival of a sequence number not
    behind the operator's tick is held until that tick; what ``take`` renders is exactly it."""
    rx = Receiver(300)
    tick, seen, held, rendered = 0, set(), {}, 0
    for it in items:
        if isinstance(it, tuple):
            seq, tick = it
            data = wire.encode(seq, 0, (1.0, 2.0 + seq, 3.0))
        else:
            data = it
        rx.handle(data, tick)
        try:
            s, _, force = wire.decode(data)
        except wire.BadPacket:
            s = None
        if s is not None and not all(abs(v) <= 100.0 for v in force):   # the default bound
            s = None
        if s is not None and s < 300 and s <= tick + rx.window and s not in seen:
            seen.add(s)
            if s >= tick:
                held[s] = force
        if isinstance(it, tuple):
            want = held.pop(tick, None)
            assert rx.take(tick) == want
            rendered += want is not None
    assert rx.c.accounted() == rx.c.datagrams == len(items)
    assert rx.c.accepted == rendered and rx.c.pending == len(held)


@pytest.mark.slow
def test_operator_survives_fuzz_over_loopback():
    n = 1500
    rx_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx_sock.bind(("127.0.0.1", 0))
    rx_sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    addr = rx_sock.getsockname()
    rng = np.random.default_rng(0)
    t0 = time.monotonic() + 0.1
    sent = [0]

    def fuzz():
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        seqs = rng.permutation(n)                   # reordered
        for k in range(3000):
            kind = k % 6
            if kind == 0:
                data = wire.encode(int(seqs[k % n]), 0, (0.1, 0.2, 0.3))
            elif kind == 1:
                data = wire.encode(int(seqs[(k - 1) % n]), 0, (0.1, 0.2, 0.3))   # duplicate
            elif kind == 2:
                data = rng.bytes(int(rng.integers(0, 64)))                       # garbage
            elif kind == 3:
                data = wire.encode(k, 0, (1, 1, 1))[: int(rng.integers(1, 31))]  # truncated
            elif kind == 4:
                data = wire.encode(k % n, 0, (1, 1, 1)) + rng.bytes(100)          # oversized
            else:
                data = wire.encode(10 ** 6 + k, 0, (1, 1, 1))                     # beyond run
            s.sendto(data, addr)
            sent[0] += 1
            if k % 10 == 0:                 # stay below the socket buffer (~256 datagrams)
                time.sleep(0.002)
        s.close()

    th = threading.Thread(target=fuzz, daemon=True)
    th.start()
    log = operate(rx_sock, np.zeros((n, 6), np.float32), ZeroOrderHold(), 20, t0)
    th.join(5)
    rx_sock.close()
    c = log.counters
    # loopback UDP may still drop under load: every datagram that arrived is accounted for
    assert sent[0] == 3000 and c.datagrams >= 0.9 * sent[0]
    assert c.accounted() == c.datagrams
    assert c.malformed >= 0.45 * c.datagrams and c.duplicate > 0 and c.stale > 0


@pytest.mark.slow
def test_demo_online_follows_the_restorer_rule(push, monkeypatch):
    """The networked demo (loopback) against the documented rule of its operator: what
    arrived is rendered as sent, what the emulator dropped is lost, a loss before L forces
    were pushed renders zero and every later one the estimator's prediction from the last L
    rendered forces and the operator states t-L+1 .. t (each tick checked given the ticks
    before it, in one batch); the figures by hand from the log."""
    from xhap.estimators import load
    from xhap.realtime import teleop

    n = 1500
    tr = push.slice(1000, 1000 + n)
    drop = gilbert_elliott(n, np.random.default_rng(1), p_gb=0.01, p_bg=0.3)
    est = load("tcn")
    L = est.window
    logs = []
    real = teleop.operate
    monkeypatch.setattr(teleop, "operate",
                        lambda *a, **k: logs.append(real(*a, **k)) or logs[-1])
    res = demo(tr, est, L, drop, 0.1, slack_s=0.02)
    (log,) = logs
    force, op = tr.force[:n].astype(np.float32), tr.operator[:n].astype(np.float32)
    got = ~log.lost
    assert res["sent"] == n
    assert res["lost"] == int(log.lost.sum()) and log.lost[drop].all()
    assert res["lost"] >= res["dropped_by_emulator"] == int(drop.sum())
    assert np.array_equal(log.rendered[got], force[got])
    filled = np.array([got[L - 1:t].any() for t in range(n)])
    assert np.array_equal(log.estimated, log.lost & filled)
    assert not log.rendered[log.lost & ~filled].any()
    ticks = np.flatnonzero(log.lost & filled)
    assert ticks.size > 0
    want = est.predict(np.stack([log.rendered[t - L:t] for t in ticks]),
                       np.stack([op[t - L + 1:t + 1] for t in ticks]))
    assert np.allclose(log.rendered[ticks], want, rtol=1e-5, atol=1e-5)
    err = np.abs(log.rendered - force).mean(axis=1)
    restored = int((log.estimated & (err <= 0.1)).sum())
    assert res["restored"] == restored
    assert res["effective_plr"] == pytest.approx((log.lost.sum() - restored) / n)
    assert res["effective_plr"] == res["offline_effective_plr"]    # paper Algorithm 2, offline
    d = res["datagrams"]
    assert d["datagrams"] == sum(v for k, v in d.items() if k != "datagrams")


def test_summary_by_hand():
    from xhap.realtime.teleop import Counters, OperatorLog, summary

    truth = np.zeros((5, 3), np.float32)
    rendered = truth.copy()
    rendered[1] = 0.05              # restored (error 0.05 <= 0.1)
    rendered[2] = 0.3               # estimated but off by 0.3: not restored
    lost = np.array([False, True, True, True, False])
    estimated = np.array([False, True, True, False, False])   # tick 3 rendered zero (not filled)
    c = Counters(datagrams=3, accepted=2, late=1)
    s = summary(OperatorLog(lost, estimated, rendered, [10.0, 30.0], c), truth, 0.1)
    assert (s["lost"], s["estimated"], s["restored"]) == (3, 2, 1)
    assert s["effective_plr"] == 2 / 5 and s["restoration_rate"] == 1 / 3
    assert s["late_packets"] == 1 and s["estimator_latency_p50_us"] == 20.0


def test_coded_wire_round_trip():
    import struct
    import zlib

    b = wire.encode_coded(70_000, 123, True, 987654321, (0.5, -1.25, 3.0))
    assert len(b) == wire.SIZE == 32
    # version 2, flags bit 0 the keep-alive, tick, packet number, 32-bit timestamp, force, CRC
    assert b[:4] == b"HX\x02\x01" and struct.unpack(">IIIfff", b[4:28]) == (
        70_000, 123, 987654321, 0.5, -1.25, 3.0)
    assert struct.unpack(">I", b[28:])[0] == zlib.crc32(b[:28])
    assert wire.decode_coded(b) == (70_000, 123, True, (0.5, -1.25, 3.0))
    assert wire.tick_of(b) == 70_000 == wire.tick_of(wire.encode(70_000, 1, (0, 0, 0)))
    with pytest.raises(wire.BadPacket):
        wire.decode(b)                        # a version-1 receiver refuses a coded packet
    assert wire.tick_of(b[:-1]) == -1


def test_the_coded_receiver_follows_its_documented_rule(push):
    """The offline coder's display and the operator's receiver (``_replay``, the code the UDP
    loop runs per tick) against the documented rule written as a plain loop
    (:func:`documented_display`), for deadband with a restorer (ridge: it reads the operator
    states) and predictive coding; deadband without a restorer against the hold of the
    arrivals in closed form. The sender is plain deadband coding (:func:`deadband_sender`)."""
    from xhap.codec import code
    from xhap.estimators import load
    from xhap.realtime.coded import _replay

    T, L, hb = 2000, 20, 20
    tr = push.slice(1000, 1000 + T)
    f, o = tr.force.astype(np.float32), tr.operator.astype(np.float32)
    lost = gilbert_elliott(T, np.random.default_rng(2), p_gb=0.02, p_bg=0.3)
    lost[:L] = False
    zoh, ridge = ZeroOrderHold(), load("ridge")
    want_sent, want_keep = deadband_sender(f, L, 0.1, 0.02, hb)
    # (the Kalman filter as restorer would display the hold here: once a keep-alive is
    # overdue, nothing has arrived for more than L ticks and its window is flat)
    for pred, rest in ((zoh, ridge), (ridge, None)):
        c = code(f[None], o[None], pred, L, 0.1, 0.02, hb, lost[None], rest)
        sent, arrived, keep = c.sent[0], c.arrived[0], c.keepalive[0]
        assert np.array_equal(arrived, sent & ~lost)         # losses fall on sent packets
        if pred is zoh:
            assert np.array_equal(sent, want_sent) and np.array_equal(keep, want_keep)
        packets = np.cumsum(sent) - 1
        values = np.where(arrived[:, None], f, 0).astype(np.float32)
        want, detected = documented_display(f[:L], o, pred, rest, L, hb, arrived, values,
                                            packets, keep)
        assert np.array_equal(c.displayed[0], want)
        assert np.array_equal(c.detected[0], detected) and detected.sum() > 0
        shown = _replay(f[:L], T, o, pred, rest, L, hb, arrived, values, packets, keep)
        assert np.array_equal(shown, want)
        if pred is zoh:       # without the restorer the receiver displays the hold
            assert not np.array_equal(want, hold(arrived, f))
            shown = _replay(f[:L], T, o, zoh, None, L, hb, arrived, values, packets, keep)
            assert np.array_equal(shown, hold(arrived, f))


@pytest.mark.slow
def test_coded_demo_online_follows_the_documented_rule(push, monkeypatch):
    """The coded demo over loopback: the operator's display against the documented rule
    (:func:`documented_display`) on the arrivals it logged, those arrivals against the
    sender's schedule (plain deadband, :func:`deadband_sender`) and the emulator's drops,
    and the figures by hand."""
    from xhap.estimators import load
    from xhap.realtime import coded

    n, L = 1500, 20
    tr = push.slice(1000, 1000 + n)
    drop = gilbert_elliott(n, np.random.default_rng(1), p_gb=0.01, p_bg=0.3)
    restorer = load("ridge")            # unlike the Kalman filter, not the hold here
    logs = []
    real = coded.operate_coded
    monkeypatch.setattr(coded, "operate_coded",
                        lambda *a, **k: logs.append(real(*a, **k)) or logs[-1])
    res = coded.demo_coded(tr, ZeroOrderHold(), restorer, L, drop, 0.1, 0.02, 20, 0.1,
                           slack_s=0.02)
    (log,) = logs
    force, op = tr.force[:n].astype(np.float32), tr.operator[:n].astype(np.float32)
    sent, keep = deadband_sender(force, L, 0.1, 0.02, 20)
    dropped = drop & sent
    dropped[:L] = False
    arrived = log["arrived"]
    assert res["sent"] == res["scheduled"] == int(sent.sum()) < n * 0.5   # far fewer packets
    assert not (arrived & ~(sent & ~dropped)).any()
    assert res["dropped_by_emulator"] == int(dropped.sum())
    assert res["received"] == int(arrived.sum()) > 0.8 * (sent & ~dropped).sum()
    assert res["received"] + res["dropped_by_emulator"] + res["deadline_misses"] == res["sent"]
    assert np.array_equal(log["values"][arrived], force[arrived])
    assert np.array_equal(log["packets"][arrived], (np.cumsum(sent) - 1)[arrived])
    assert np.array_equal(log["keepalive"][arrived], keep[arrived])
    first = np.where(arrived[:L, None], force[:L], 0)
    want, detected = documented_display(first, op, ZeroOrderHold(), restorer, L, 20, arrived,
                                        log["values"], log["packets"], log["keepalive"])
    assert np.array_equal(log["shown"], want)
    assert res["online_equals_offline"]              # what the demo reports of its replay
    assert res["detected"] == int(detected.sum()) > 0
    fill = np.arange(n) < L             # and the restorer took over somewhere (not the hold)
    assert not np.array_equal(want, hold(arrived | fill, np.where((arrived | fill)[:, None],
                                                                  log["values"], 0)))
    # the share of ticks after the fill outside the JND: |shown - F| > 0.1 |F| + 0.02 N
    off = (np.linalg.norm(log["shown"][L:] - force[L:], axis=1)
           > 0.1 * np.linalg.norm(force[L:], axis=1) + 0.02)
    assert res["perceptual_error"] == pytest.approx(off.mean())
    assert res["datagrams"]["malformed"] == 0
