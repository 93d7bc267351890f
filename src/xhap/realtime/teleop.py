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

from ..errors import XhapError
from ..metrics import restored_share
from . import wire
from .receive import TICK_S, Clock, Counters, Receiver
from .restorer import Restorer

__all__ = ["TICK_S", "Clock", "Counters", "Receiver", "OperatorLog", "operate", "serve",
           "emulate", "demo", "summary", "figures", "with_peer"]


def _sleep_until(t: float) -> None:
    while True:
        d = t - time.monotonic()
        if d <= 0:
            return
        time.sleep(min(d, 2e-4) if d > 3e-4 else 0)


def recv_before(sock: socket.socket, wake: float, spin: bool = False):
    """One datagram ``(data, source)`` received before monotonic time ``wake``, else None
    (the caller loops until its deadline). A socket timeout waits in whole milliseconds
    (rounded up), so the wait wakes :data:`POLL_GRAIN_S` early and closes in with short
    sleeps: a missing packet is restored at its deadline, not up to a millisecond after it.
    ``spin``: poll without sleeping (warm caches; a core of its own)."""
    now = time.monotonic()
    near = wake - now < POLL_GRAIN_S
    if spin or near:
        sock.setblocking(False)
    else:
        sock.settimeout(wake - now - POLL_GRAIN_S)
    try:
        return sock.recvfrom(2048)
    except (BlockingIOError, TimeoutError):
        if near and not spin:
            time.sleep(min(max(wake - time.monotonic(), 0.0), 1e-4))
        return None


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
    # ticks rendered more than LATE_TICK_S after their deadline (the loop fell behind),
    # estimates that were not finite (the last rendered force held instead: what is rendered
    # is always finite), and the times the clock followed a shifted stream
    late_ticks: int = 0
    nonfinite: int = 0
    resyncs: int = 0


LATE_TICK_S = 1e-3
POLL_GRAIN_S = 1.2e-3      # a blocking wait's rounding (1 ms) and margin: polled below this


def operate(sock: socket.socket, operator: np.ndarray, estimator, window: int,
            t0: float | None, slack_s: float = 2e-3, lead_s: float = 5e-4,
            spin: bool = False, peer=None, max_force_n: float = 100.0,
            sync_packets: int = 4, tolerance_s: float = 0.02, resync_s: float = 0.1,
            sync_timeout_s: float = 30.0) -> OperatorLog:
    """Run the operator's 1 kHz loop over len(operator) ticks; tick i's deadline is
    t0 + i ms + slack (the one-way budget). ``t0`` None: synchronise on a run of
    ``sync_packets`` consistent packets of one source (:class:`Clock`); ``peer`` (HOST, PORT):
    take packets only from it (default: the source the clock synchronised on, or with a given
    ``t0`` the first whose timing fits). Forces beyond ``max_force_n`` are malformed.

    With a speculating estimator (``Restorer.can_speculate``), a packet still missing
    ``lead_s`` before its deadline triggers ``prepare_next``: a loss then costs only
    ``finish`` after the deadline. ``spin``: poll without sleeping from there to the deadline,
    which keeps the weights in cache (after a sleep the same call takes several times longer,
    see docs/realtime.md); it wants a core of its own, so it is off by default."""
    n = operator.shape[0]
    clock = Clock(t0, peer, sync_packets, tolerance_s, resync_s)
    rx = Receiver(n, max_force_n=max_force_n, clock=clock)
    r = Restorer(estimator, window)
    lost = np.zeros(n, bool)
    estimated = np.zeros(n, bool)
    rendered = np.zeros((n, 3), np.float32)
    lat = []
    late_ticks = nonfinite = 0
    if not clock.synced:
        give_up = time.monotonic() + sync_timeout_s
        while not clock.synced:
            wait = give_up - time.monotonic()
            if wait <= 0:
                raise XhapError(f"no consistent stream of packets within {sync_timeout_s:g} s "
                                f"({rx.c.datagrams} datagrams, {rx.c.malformed} malformed)")
            sock.settimeout(wait)
            try:
                data, src = sock.recvfrom(2048)
            except TimeoutError:
                continue
            rx.handle(data, 0, src, time.monotonic())
    for tick in range(n):
        prepared = not r.can_speculate
        # block in recv until the packet, the prepare time or the deadline (no polling); the
        # deadline follows the clock, which a re-sync may move
        while tick not in rx.early:
            now = time.monotonic()
            deadline = clock.t0 + tick * TICK_S + slack_s
            if now >= deadline:
                break
            if not prepared and now >= deadline - lead_s:
                r.prepare_next()            # wasted (harmlessly) if the packet still comes
                prepared = True
                continue
            got = recv_before(sock, deadline if prepared else deadline - lead_s,
                              prepared and spin)
            if got is not None:
                rx.handle(got[0], tick, got[1], time.monotonic())
        f = rx.take(tick)
        if f is None:
            lost[tick] = True
            estimated[tick] = r.filled      # before the buffer fills a loss renders zero
            t = time.perf_counter_ns()
            out = r.step(None, operator[tick])
            lat.append((time.perf_counter_ns() - t) / 1e3)
        else:
            out = r.step(f, operator[tick])
        if not np.isfinite(out).all():      # the Restorer guarantees it; counted, never shown
            nonfinite += 1
            out = rendered[tick - 1] if tick else np.zeros(3, np.float32)
        rendered[tick] = out
        if time.monotonic() > clock.t0 + tick * TICK_S + slack_s + LATE_TICK_S:
            late_ticks += 1
    # drain what is still in flight so every datagram is accounted for
    sock.setblocking(False)
    end = time.monotonic() + 0.05
    while time.monotonic() < end:
        try:
            data, src = sock.recvfrom(2048)
            rx.handle(data, n, src, time.monotonic())
        except BlockingIOError:
            time.sleep(1e-3)
    rx.finish()
    return OperatorLog(lost, estimated, rendered, lat, rx.c, late_ticks,
                       nonfinite + r.nonfinite, clock.resyncs)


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
            "late_ticks": int(log.late_ticks), "nonfinite_estimates": int(log.nonfinite),
            "clock_resyncs": int(log.resyncs),
            "estimator_latency_p50_us": float(np.percentile(lat, 50)),
            "estimator_latency_p99_us": float(np.percentile(lat, 99)),
            "estimator_latency_p999_us": float(np.percentile(lat, 99.9)),
            "datagrams": {k: int(v) for k, v in log.counters.__dict__.items()}}
