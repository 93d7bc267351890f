"""Networked teleoperation over UDP on loopback: teleoperator, loss emulator, operator.

* :func:`serve` (teleoperator) replays a trace at 1 kHz, one 32-byte packet per ms.
* :func:`emulate` forwards packets and drops those that a loss mask marks (from the link
  model at a mean SNR, or a Gilbert-Elliott chain), by sequence number.
* :func:`operate` (operator) keeps a 1 ms tick; a packet that has not arrived by its tick's
  deadline is restored by :class:`~xhap.realtime.Restorer` (deployable semantics). The receiver
  survives malformed, truncated, oversized, duplicate, late and reordered datagrams, and counts
  every one of them.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..metrics import restored_share
from . import wire
from .restorer import Restorer

TICK_S = 1e-3


@dataclass
class Counters:
    datagrams: int = 0
    malformed: int = 0
    duplicate: int = 0
    late: int = 0          # arrived after its tick's deadline
    stale: int = 0         # sequence beyond the session, or far ahead of the tick
    accepted: int = 0      # valid, new, in time (used at its tick)
    pending: int = 0       # valid, early, still waiting for its tick when the run ended

    def accounted(self) -> int:
        return (self.malformed + self.duplicate + self.late + self.stale + self.accepted
                + self.pending)


class Receiver:
    """Datagram bookkeeping of the operator side, independent of sockets (fuzz-tested)."""

    def __init__(self, n_ticks: int, window: int = 10_000):
        self.n, self.window = n_ticks, window
        self.c = Counters()
        self.seen = np.zeros(n_ticks, dtype=bool)
        self.early: dict[int, tuple] = {}

    def handle(self, data: bytes, tick: int) -> None:
        """Account for one datagram received while the operator is at ``tick``."""
        self.c.datagrams += 1
        try:
            seq, _ts, force = wire.decode(data)
        except wire.BadPacket:
            self.c.malformed += 1
            return
        if seq >= self.n or seq > tick + self.window:
            self.c.stale += 1
            return
        if self.seen[seq]:
            self.c.duplicate += 1
            return
        self.seen[seq] = True
        if seq < tick:
            self.c.late += 1
            return
        self.early[seq] = force
        self.c.pending += 1

    def take(self, tick: int):
        """The force for ``tick`` if it arrived in time, else None."""
        f = self.early.pop(tick, None)
        if f is not None:
            self.c.pending -= 1
            self.c.accepted += 1
        return f


def _sleep_until(t: float) -> None:
    while True:
        d = t - time.monotonic()
        if d <= 0:
            return
        time.sleep(min(d, 2e-4) if d > 3e-4 else 0)


def serve(force: np.ndarray, dest: tuple[str, int], t0: float, stop: threading.Event) -> int:
    """Send force[i] at t0 + i ms to ``dest``; returns the number of packets sent."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = 0
    try:
        for i in range(force.shape[0]):
            if stop.is_set():
                break
            _sleep_until(t0 + i * TICK_S)
            s.sendto(wire.encode(i, int(time.monotonic() * 1e6), force[i]), dest)
            sent += 1
    finally:
        s.close()
    return sent


def emulate(sock: socket.socket, dest: tuple[str, int], drop: np.ndarray,
            stop: threading.Event, stats: dict) -> None:
    """Forward datagrams from ``sock`` to ``dest``, dropping the sequences marked in ``drop``."""
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.05)
    stats.update(forwarded=0, dropped=0)
    try:
        while not stop.is_set():
            try:
                data, _ = sock.recvfrom(2048)
            except TimeoutError:
                continue
            seq = wire.tick_of(data)            # either version
            if 0 <= seq < drop.size and drop[seq]:
                stats["dropped"] += 1
                continue
            out.sendto(data, dest)
            stats["forwarded"] += 1
    finally:
        out.close()


@dataclass
class OperatorLog:
    lost: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    estimated: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    rendered: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    latency_us: list = field(default_factory=list)
    counters: Counters = field(default_factory=Counters)


def operate(sock: socket.socket, operator: np.ndarray, estimator, window: int,
            t0: float | None, slack_s: float = 2e-3, lead_s: float = 5e-4,
            spin: bool = False) -> OperatorLog:
    """Run the operator's 1 kHz loop over len(operator) ticks; tick i's deadline is
    t0 + i ms + slack (the one-way budget). ``t0`` None: synchronise on the first valid
    packet (its sequence number and arrival time fix the clock).

    With a speculating estimator (``Restorer.can_speculate``), a packet still missing
    ``lead_s`` before its deadline triggers ``prepare_next``: a loss then costs only
    ``finish`` after the deadline. ``spin``: poll without sleeping from there to the deadline,
    which keeps the weights in cache (after a sleep the same call takes several times longer,
    see docs/realtime.md); it wants a core of its own, so it is off by default."""
    n = operator.shape[0]
    rx = Receiver(n)
    r = Restorer(estimator, window)
    lost = np.zeros(n, bool)
    estimated = np.zeros(n, bool)
    rendered = np.zeros((n, 3), np.float32)
    lat = []
    if t0 is None:
        sock.settimeout(30.0)
        while t0 is None:
            data, _ = sock.recvfrom(2048)
            try:
                seq = wire.decode(data)[0]
                t0 = time.monotonic() - seq * TICK_S
            except wire.BadPacket:
                pass
            rx.handle(data, 0)
    for tick in range(n):
        deadline = t0 + tick * TICK_S + slack_s
        prepared = not r.can_speculate
        # block in recv until the packet, the prepare time or the deadline (no polling)
        while tick not in rx.early:
            now = time.monotonic()
            if now >= deadline:
                break
            if not prepared and now >= deadline - lead_s:
                r.prepare_next()            # wasted (harmlessly) if the packet still comes
                prepared = True
                continue
            wake = deadline if prepared else deadline - lead_s
            if prepared and spin:
                sock.setblocking(False)
            else:
                sock.settimeout(max(wake - now, 1e-6))
            try:
                data, _ = sock.recvfrom(2048)
            except (BlockingIOError, TimeoutError):
                continue
            rx.handle(data, tick)
        f = rx.take(tick)
        if f is None:
            lost[tick] = True
            estimated[tick] = r.filled      # before the buffer fills a loss renders zero
            t = time.perf_counter_ns()
            rendered[tick] = r.step(None, operator[tick])
            lat.append((time.perf_counter_ns() - t) / 1e3)
        else:
            rendered[tick] = r.step(f, operator[tick])
    # drain what is still in flight so every datagram is accounted for
    sock.setblocking(False)
    end = time.monotonic() + 0.05
    while time.monotonic() < end:
        try:
            data, _ = sock.recvfrom(2048)
            rx.handle(data, n)
        except BlockingIOError:
            time.sleep(1e-3)
    return OperatorLog(lost, estimated, rendered, lat, rx.c)


def with_peer(arrays: dict, estimator, window: int, run):
    """Start the teleoperator and the emulator in a child process (:mod:`xhap.realtime.peer`,
    fed ``arrays``), warm ``estimator``, and run ``run(socket, t0)`` as the operator in this
    process; returns (what ``run`` returns, packets sent, the emulator's counters)."""
    import json
    import subprocess
    import sys
    import tempfile

    rx_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx_sock.bind(("127.0.0.1", 0))
    # warm the estimator before the clock starts (first calls allocate)
    for _ in range(20):
        estimator.predict(np.zeros((1, window, 3), np.float32), np.zeros((1, window, 6),
                                                                        np.float32))
    sent, stats = 0, {}
    with tempfile.TemporaryDirectory() as tmp:
        npz = f"{tmp}/peer.npz"
        np.savez(npz, **arrays)
        host, port = rx_sock.getsockname()
        proc = subprocess.Popen([sys.executable, "-m", "xhap.realtime.peer", "--npz", npz,
                                 "--to", f"{host}:{port}"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True)
        try:
            if not proc.stdout.readline().startswith("ready"):
                raise RuntimeError("the teleoperator process did not start")
            t0 = time.monotonic() + 0.2
            proc.stdin.write(f"t0 {t0!r}\n")
            proc.stdin.flush()
            log = run(rx_sock, t0)
            line = proc.stdout.readline()
            if line:
                res = json.loads(line)
                sent, stats = res["sent"], res["stats"]
            proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            rx_sock.close()
    return log, sent, stats


def demo(trace, estimator, window: int, drop: np.ndarray, threshold: float = 0.1,
         slack_s: float = 2e-3, spin: bool = False) -> dict:
    """Teleoperator -> emulator -> operator on loopback; returns the demo's figures.

    The teleoperator and the emulator run in a child process (:mod:`xhap.realtime.peer`), the
    operator in this one, as they would on two machines: the operator's loop and its latency
    figures then share no interpreter lock with the sender."""
    from ..restoration import restore_loop

    n = drop.size
    force = trace.force[:n].astype(np.float32)
    op = trace.operator[:n].astype(np.float32)
    log, sent, stats = with_peer(
        {"force": force, "drop": np.asarray(drop, bool)}, estimator, window,
        lambda sock, t0: operate(sock, op, estimator, window, t0, slack_s, spin=spin))
    off = restore_loop(force, op, log.lost, estimator, window, threshold, "deployable")
    return figures(log, sent, stats, force, threshold,
                   offline_effective_plr=off.effective_plr)


def figures(log: OperatorLog, sent: int, stats: dict, force: np.ndarray, threshold: float,
            **extra) -> dict:
    """The demo's figures from the operator's log, the packets sent and the emulator's
    counters; ``extra`` goes in before the latency and datagram entries."""
    summ = summary(log, force, threshold)
    return {"sent": int(sent), "received": int(log.counters.accepted),
            "lost": summ["lost"], "restored": summ["restored"],
            "effective_plr": summ["effective_plr"],
            "deadline_misses": summ["lost"] - int(stats.get("dropped", 0)),
            "dropped_by_emulator": int(stats.get("dropped", 0)), **extra,
            **{k: v for k, v in summ.items() if k.startswith("estimator_")},
            "datagrams": summ["datagrams"]}


def summary(log: OperatorLog, true_force: np.ndarray, threshold: float = 0.1) -> dict:
    """The operator's figures against the true forces of the run (known here because the demo
    replays a recorded trace): a lost tick is restored if its rendered force is within
    ``threshold`` N (mean absolute error over the 3 axes) of the truth."""
    n = log.lost.size
    err = np.abs(log.rendered - np.asarray(true_force[:n], np.float32)).mean(axis=1)
    lost = int(log.lost.sum())
    restored = int((log.estimated & (err <= threshold)).sum())
    lat = np.asarray(log.latency_us) if log.latency_us else np.zeros(1)
    return {"ticks": n, "lost": lost, "estimated": int(log.estimated.sum()),
            "restored": restored, "restoration_rate": restored_share(restored, lost),
            "effective_plr": (lost - restored) / n if n else 0.0,
            "late_packets": int(log.counters.late),
            "estimator_latency_p50_us": float(np.percentile(lat, 50)),
            "estimator_latency_p99_us": float(np.percentile(lat, 99)),
            "estimator_latency_p999_us": float(np.percentile(lat, 99.9)),
            "datagrams": {k: int(v) for k, v in log.counters.__dict__.items()}}
