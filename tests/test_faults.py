"""The operator's loop against a hostile network: a fault-injecting UDP proxy on 127.0.0.1.

The proxy runs in its own process (this file is also its program, ``python test_faults.py``):
a teleoperator thread replays a trace at 1 kHz into it, and it forwards each datagram to the
operator after the faults of the case: duplicates, reordering, delays past the deadline,
truncation, bit flips, garbage, and forged packets with a valid checksum (a NaN force, a
sequence number 300 ticks ahead, a stale one of 2^32 - 5 first, copies from another source),
each bounded in count. The operator (:func:`xhap.realtime.teleop.operate`, synchronising its
own clock) runs here with the hold as its estimator, so every rendered tick can be checked
against the rule: the packet's force if it was used, else the force rendered the tick before.
"""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib

import numpy as np
import pytest

N = 2000                     # ticks per run (2 s)
FAULTS = ("duplicate", "reorder", "delay", "truncate", "flip", "garbage", "nan", "future",
          "stale", "foreign")


def _forged(seq: int, force) -> bytes:
    """A version-1 packet with a valid checksum around any force (NaN included)."""
    body = struct.pack(">HBBIQfff", 0x4858, 1, 0, seq & 0xFFFFFFFF, 0, *force)
    return body + struct.pack(">I", zlib.crc32(body))


def proxy_main(argv) -> int:
    """The proxy's process: ``ready PORT`` on stdout, then ``t0 SECONDS`` on stdin; at the
    end one JSON line with what it sent to the operator per kind."""
    from xhap.realtime import wire
    from xhap.realtime.teleop import serve

    dest_port, faults, seed = int(argv[0]), set(argv[1].split(",")) - {""}, int(argv[2])
    dest = ("127.0.0.1", dest_port)
    force = np.load(argv[3])
    rng = np.random.default_rng(seed)
    inbound = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)      # from the teleoperator
    inbound.bind(("127.0.0.1", 0))
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)         # the operator's peer
    peer.bind(("127.0.0.1", 0))
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)        # a forger elsewhere
    other.bind(("127.0.0.1", 0))
    print(f"ready {inbound.getsockname()[1]}", flush=True)
    t0 = float(sys.stdin.readline().split()[1])
    stop = threading.Event()
    sender = threading.Thread(target=lambda: serve(force, inbound.getsockname(), t0, stop))
    sender.start()
    sent = {"forwarded": 0, "injected": 0}
    budget = {f: 40 for f in faults}                 # every fault bounded in count
    held: list = []                                  # (release time, datagram)

    def out(data, sock=peer, kind="injected"):
        sock.sendto(data, dest)
        sent[kind] += 1

    def fault(name, p):
        if name in faults and budget[name] > 0 and rng.random() < p:
            budget[name] -= 1
            return True
        return False

    if "stale" in faults:                            # a valid packet from the far past, first
        out(_forged(2 ** 32 - 5, (0.1, 0.1, 0.1)))
    inbound.settimeout(2e-4)
    end = t0 + N * 1e-3 + 0.1
    while time.monotonic() < end:
        now = time.monotonic()
        for item in [h for h in held if h[0] <= now]:
            held.remove(item)
            out(item[1], kind="forwarded")
        try:
            data, _ = inbound.recvfrom(2048)
        except TimeoutError:
            continue
        seq = wire.tick_of(data)
        if fault("garbage", 0.03):
            out(rng.bytes(int(rng.integers(0, 80))))
        if fault("nan", 0.03):                       # a valid checksum around NaN, first
            out(_forged(seq, (float("nan"), 0.0, float("inf"))))
        if fault("future", 0.03):                    # 300 ticks ahead: would steal their slot
            out(_forged(seq + 300, (9.0, 9.0, 9.0)))
        if seq > 200 and fault("foreign", 0.05):     # a copy from another source, earlier
            out(_forged(seq, (5.0, 5.0, 5.0)), sock=other)
        if fault("truncate", 0.02):
            out(data[: int(rng.integers(1, 31))])
            continue                                 # what arrives is the truncated one
        if fault("flip", 0.02):
            bad = bytearray(data)
            bad[int(rng.integers(0, 32))] ^= 1 << int(rng.integers(0, 8))
            out(bytes(bad))
            continue
        if fault("duplicate", 0.03):
            held.append((now + 1e-3 * rng.integers(0, 5), data))
        if fault("delay", 0.02):                     # past the deadline: late
            held.append((now + 0.008, data))
            continue
        if fault("reorder", 0.03):                   # overtaken by the next one, in time
            held.append((now + 1.2e-3, data))
            continue
        out(data, kind="forwarded")
    for _, data in held:
        out(data, kind="forwarded")
    stop.set()
    sender.join()
    print(json.dumps(sent), flush=True)
    return 0


def _run(tmp_path, faults: tuple[str, ...], seed: int = 0, operator=None):
    """(the operator's log, the proxy's counts, the trace's forces) of one run; ``operator``
    (socket, t0) -> log, default the Python one synchronising its own clock."""
    from xhap.estimators.classical import ZeroOrderHold
    from xhap.realtime.teleop import operate
    from xhap.traces.dataset import _one

    if operator is None:
        def operator(sock, _t0):
            return operate(sock, np.zeros((N, 6), np.float32), ZeroOrderHold(), 20, None)

    force = _one(("dyn_push", 0, 3, 5.0)).force[:N].astype(np.float32)
    np.save(tmp_path / "force.npy", force)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    proc = subprocess.Popen([sys.executable, __file__, str(sock.getsockname()[1]),
                             ",".join(faults), str(seed), str(tmp_path / "force.npy")],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("ready")
        t0 = time.monotonic() + 0.3
        proc.stdin.write(f"t0 {t0!r}\n")
        proc.stdin.flush()
        cpu = time.process_time()
        log = operator(sock, t0)
        log.cpu_s = time.process_time() - cpu         # this process: the operator's work
        sent = json.loads(proc.stdout.readline())
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
        sock.close()
    return log, sent, force


def _check_rendered(log, force):
    """Every tick by the hold's rule: a used packet's force, else the last rendered force (zero
    before the window has filled); nothing forged, nothing non-finite."""
    r = log.rendered
    assert np.isfinite(r).all() and log.nonfinite == 0
    got = ~log.lost
    assert np.array_equal(r[got], force[got])
    filled = np.array([got[19:t].any() for t in range(N)])
    for t in np.flatnonzero(log.lost):
        want = r[t - 1] if filled[t] else np.zeros(3, np.float32)
        assert np.array_equal(r[t], want), t


def _check_counts(log, sent):
    c = log.counters
    assert c.datagrams == sent["forwarded"] + sent["injected"]      # every datagram counted
    assert c.accounted() == c.datagrams
    assert c.accepted + c.pending <= sent["forwarded"]


@pytest.mark.slow
def test_each_fault_is_counted_and_never_rendered(tmp_path):
    """One fault kind at a time, each asserted where it must land."""
    lands = {"duplicate": "duplicate", "delay": "late", "truncate": "malformed",
             "flip": "malformed", "garbage": "malformed", "nan": "malformed",
             "future": "inconsistent", "stale": "stale", "foreign": "foreign"}
    for fault in FAULTS:
        log, sent, force = _run(tmp_path, (fault,), seed=1)
        _check_rendered(log, force)
        _check_counts(log, sent)
        c = log.counters
        if fault in lands:
            assert getattr(c, lands[fault]) > 0, (fault, c)
        if fault in ("reorder", "future", "stale", "foreign", "nan", "garbage", "duplicate"):
            # nothing real was displaced: every true packet was used, or came after its
            # deadline (the machine's own jitter, counted late) or before the clock was fixed
            assert c.accepted + c.late + c.unsynced == N == c.accepted + log.lost.sum(), \
                (fault, c)
        if fault != "duplicate":
            assert c.duplicate == 0, (fault, c)
        assert log.resyncs == 0


@pytest.mark.slow
def test_worst_mix_keeps_the_deadlines_of_the_clean_stream(tmp_path):
    """Every fault at once, against the clean stream, the two interleaved twice (a shared
    machine's load moves between runs): the loop's work grows by at most 2x (CPU time of the
    operator's process), its best worst-mix run is late on at most twice the ticks of its worst
    clean run plus 1 % of the run (the noise floor of a loaded 2-core machine), it renders only
    the rule's forces, and its counts add up to the datagrams the proxy sent."""
    clean, worst = [], []
    for k in range(2):
        log, sent, force = _run(tmp_path, ())
        _check_rendered(log, force)
        _check_counts(log, sent)
        assert log.counters.accepted + log.counters.late + log.counters.unsynced == N
        clean.append(log)
        log, sent, force = _run(tmp_path, FAULTS, seed=2 + k)
        _check_rendered(log, force)
        _check_counts(log, sent)
        c = log.counters
        assert c.malformed > 0 and c.foreign > 0 and c.inconsistent > 0 and c.stale > 0
        worst.append(log)
    late = ([w.late_ticks for w in worst], [c.late_ticks for c in clean])
    assert min(late[0]) <= 2 * max(late[1]) + N // 100, late
    cpu = ([w.cpu_s for w in worst], [c.cpu_s for c in clean])
    assert min(cpu[0]) <= 2 * max(cpu[1]), cpu


@pytest.mark.slow
def test_libxhap_operator_under_the_worst_mix(tmp_path):
    """The C operator (xhap-operator, a given t0) under every fault at once: the hold's rule on
    every tick, forged and non-physical packets counted and never rendered."""
    from xhap.estimators.classical import ZeroOrderHold
    from xhap.realtime import native
    from xhap.realtime.bundle import write_bundle
    from xhap.realtime.libxhap import build
    from xhap.realtime.teleop_c import run_operator
    from xhap.traces.formats import save_csv
    from xhap.traces.schema import Trace

    if not native.has_compiler():
        pytest.skip("no C compiler on this machine")
    exe = build("operator")
    bundle = write_bundle(ZeroOrderHold(), tmp_path / "zoh.bundle", 20)
    z = np.zeros((N, 3))
    csv = save_csv(Trace(np.arange(N) / 1e3, z, z, z), tmp_path / "ops.csv")
    log, sent, force = _run(tmp_path, FAULTS, seed=3, operator=lambda sock, t0: run_operator(
        exe, bundle, csv, sock, t0, N, 2e-3))
    log.estimated[:] = log.lost
    _check_rendered(log, force)
    c = log.counters
    assert c.datagrams <= sent["forwarded"] + sent["injected"]
    assert c.malformed > 0 and c.foreign > 0 and c.inconsistent > 0 and c.stale > 0
    assert c.accepted == int((~log.lost).sum())


if __name__ == "__main__":
    sys.exit(proxy_main(sys.argv[1:]))
