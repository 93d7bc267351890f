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


def test_wire_round_trip_and_size():
    b = wire.encode(123456, 987654321, (0.5, -1.25, 3.0))
    assert len(b) == 32 == wire.SIZE            # 256 bits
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


def test_demo_online_equals_offline():
    from xhap.estimators import load
    from xhap.traces.dataset import _one

    tr = _one(("dyn_push", 0, 3, 6.0)).slice(1000, 2500)
    drop = gilbert_elliott(1500, np.random.default_rng(1), p_gb=0.01, p_bg=0.3)
    est = load("tcn")
    res = demo(tr, est, est.window, drop, 0.1, slack_s=0.02)
    assert res["sent"] == 1500
    assert res["lost"] >= res["dropped_by_emulator"] == int(drop.sum())
    assert res["effective_plr"] == res["offline_effective_plr"]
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
    b = wire.encode_coded(70_000, 123, True, 987654321, (0.5, -1.25, 3.0))
    assert len(b) == wire.SIZE == 32
    assert wire.decode_coded(b) == (70_000, 123, True, (0.5, -1.25, 3.0))
    assert wire.tick_of(b) == 70_000 == wire.tick_of(wire.encode(70_000, 1, (0, 0, 0)))
    with pytest.raises(wire.BadPacket):
        wire.decode(b)                        # a version-1 receiver refuses a coded packet
    assert wire.tick_of(b[:-1]) == -1


def test_the_coded_receiver_replays_the_offline_coder():
    """The operator's receiver (``_replay``, the code the UDP loop runs per tick) given the
    offline coder's arrivals displays exactly what the coder displays."""
    from xhap.codec import code
    from xhap.estimators import load
    from xhap.realtime.coded import _replay
    from xhap.traces.dataset import _one

    tr = _one(("dyn_push", 0, 3, 6.0)).slice(1000, 3000)
    f, o = tr.force.astype(np.float32), tr.operator.astype(np.float32)
    lost = gilbert_elliott(2000, np.random.default_rng(2), p_gb=0.02, p_bg=0.3)
    lost[:20] = False
    for pred, rest in ((ZeroOrderHold(), load("kalman")), (load("ridge"), None)):
        c = code(f[None], o[None], pred, 20, 0.1, 0.02, 20, lost[None], rest)
        packets = np.cumsum(c.sent[0]) - 1
        values = np.where(c.arrived[0][:, None], f, 0).astype(np.float32)
        shown = _replay(f[:20], 2000, o, pred, rest, 20, 20, c.arrived[0], values, packets,
                        c.keepalive[0])
        assert np.array_equal(shown, c.displayed[0])
        assert c.detected.sum() > 0


def test_coded_demo_online_equals_offline():
    from xhap.estimators import load
    from xhap.realtime.coded import demo_coded
    from xhap.traces.dataset import _one

    tr = _one(("dyn_push", 0, 3, 6.0)).slice(1000, 2500)
    drop = gilbert_elliott(1500, np.random.default_rng(1), p_gb=0.01, p_bg=0.3)
    res = demo_coded(tr, ZeroOrderHold(), load("kalman"), 20, drop, 0.1, 0.02, 20, 0.1,
                     slack_s=0.02)
    assert res["online_equals_offline"]
    assert res["sent"] == res["scheduled"] < 1500 * 0.5         # coded: far fewer packets
    assert res["received"] + res["dropped_by_emulator"] + res["deadline_misses"] == res["sent"]
    assert res["perceptual_error"] == res["offline_perceptual_error"]
    assert res["datagrams"]["malformed"] == 0
