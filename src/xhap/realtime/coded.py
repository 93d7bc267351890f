"""The UDP teleoperation demo with a perceptually coded stream (``xhap teleop demo --codec``).

The teleoperator sends only the packets its coder decides (:func:`xhap.codec.code`; the
sender's decisions do not depend on what the receiver gets, so its schedule is computed before
the clock starts and replayed at 1 kHz), as version-2 packets carrying the sample index, the
packet number and the keep-alive flag (:mod:`.wire`). The loss emulator drops by sample index.
The operator keeps its 1 ms tick: a packet for the tick that has arrived by the deadline is
displayed; otherwise its :class:`~xhap.codec.stream.CodedReceiver` (the one the offline coder
runs) predicts, detects losses by sequence gap or overdue keep-alive, and restores. The demo
replays the same arrivals offline through a fresh receiver and reports both: the online
display equals the offline one exactly.
"""

from __future__ import annotations

import socket
import time

import numpy as np

from ..codec.metrics import stream_metrics
from ..codec.stream import CodedReceiver, _finite, code
from ..handover import of
from . import wire
from .teleop import TICK_S, _sleep_until, recv_before, with_peer


def schedule(force: np.ndarray, operator: np.ndarray, predictor, window: int, k: float,
             a: float, heartbeat: int):
    """(sent [n], keep-alive [n], packet number [n]) of the sender for one trace."""
    c = code(force[None], operator[None], predictor, window, k, a, heartbeat)
    sent = c.sent[0]
    return sent, c.keepalive[0], np.cumsum(sent) - 1


def serve_coded(force, sent, keepalive, dest, t0: float, stop) -> int:
    """Send force[i] at t0 + i ms where ``sent[i]``; returns the packets sent."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    packet = 0
    try:
        for i in np.flatnonzero(sent).tolist():
            if stop.is_set():
                break
            _sleep_until(t0 + i * TICK_S)
            s.sendto(wire.encode_coded(i, packet, bool(keepalive[i]),
                                       int(time.monotonic() * 1e6), force[i]), dest)
            packet += 1
    finally:
        s.close()
    return packet


def _replay(first, T, operator, predictor, restorer, window, heartbeat, arrived, values,
            packets, keepalive) -> np.ndarray:
    """The display of a receiver given these arrivals: [T, 3]."""
    L = window
    rx = CodedReceiver(first[None], T, heartbeat, restorer,
                       of(restorer if restorer is not None else predictor))
    for t in range(L, T):
        o = operator[None, t - L + 1:t + 1]
        arr = np.array([arrived[t]])
        est = values[None, t] if arrived[t] else _finite(
            predictor.predict(rx.window(t), o), rx.hist[:, t - 1])
        rx.step(t, est, arr, values[None, t], np.array([packets[t]]),
                np.array([keepalive[t]]), o)
    return rx.disp[0]


def operate_coded(sock, operator, predictor, restorer, window: int, heartbeat: int,
                  t0: float, slack_s: float = 2e-3, peer=None, max_force_n: float = 100.0,
                  tolerance_s: float = 0.02) -> dict:
    """The operator's 1 kHz loop over a coded stream: per tick, the packet of this tick if it
    arrives by t0 + tick ms + slack, else the receiver's own estimate. The raw stream's rules
    (:class:`~xhap.realtime.teleop.Receiver`): a force not finite or beyond ``max_force_n`` is
    malformed; only ``peer`` (default: the source of the first packet that fits the clock) is
    heard; a packet more than ``tolerance_s`` ahead of its tick's time is inconsistent."""
    T, L = operator.shape[0], window
    arrived = np.zeros(T, bool)
    values = np.zeros((T, 3), np.float32)
    packets = np.full(T, -1)
    keep = np.zeros(T, bool)
    shown = np.zeros((T, 3), np.float32)
    early: dict = {}
    counts = {"datagrams": 0, "malformed": 0, "foreign": 0, "duplicate": 0,
              "inconsistent": 0, "late": 0}
    rx = None
    for tick in range(T):
        deadline = t0 + tick * TICK_S + slack_s
        while tick not in early:
            now = time.monotonic()
            if now >= deadline:
                break
            got = recv_before(sock, deadline)
            if got is None:
                continue
            data, src = got
            counts["datagrams"] += 1
            try:
                i, p, ka, f = wire.decode_coded(data)
            except wire.BadPacket:
                counts["malformed"] += 1
                continue
            if not wire.physical(f, max_force_n):
                counts["malformed"] += 1
            elif peer is not None and src != peer:
                counts["foreign"] += 1
            elif i < tick or i >= T:
                counts["late"] += 1
            elif i in early:
                counts["duplicate"] += 1
            elif time.monotonic() < t0 + i * TICK_S - tolerance_s:
                counts["inconsistent"] += 1
            else:
                peer = src if peer is None else peer
                early[i] = (p, ka, f)
        got = early.pop(tick, None)
        if got is not None:
            arrived[tick], packets[tick], keep[tick] = True, got[0], got[1]
            values[tick] = got[2]
        if tick < L:                     # the window's fill: what arrived of it
            shown[tick] = values[tick]
            continue
        if rx is None:
            rx = CodedReceiver(shown[None, :L], T, heartbeat, restorer,
                               of(restorer if restorer is not None else predictor))
        o = operator[None, tick - L + 1:tick + 1]
        est = values[None, tick] if got is not None else _finite(
            predictor.predict(rx.window(tick), o), rx.hist[:, tick - 1])
        shown[tick] = rx.step(tick, est, np.array([got is not None]), values[None, tick],
                              np.array([packets[tick]]), np.array([keep[tick]]), o)[0]
    return {"shown": shown, "arrived": arrived, "values": values, "packets": packets,
            "keepalive": keep, "counts": counts, "receiver": rx}


def demo_coded(trace, predictor, restorer, window: int, drop: np.ndarray, k: float,
               a: float, heartbeat: int, k_jnd: float, slack_s: float = 2e-3) -> dict:
    """Teleoperator (coded) -> emulator -> operator on loopback, in the same two processes as
    :func:`xhap.realtime.teleop.demo`; the online figures and the offline replay's."""
    n = drop.size
    force = trace.force[:n].astype(np.float32)
    op = trace.operator[:n].astype(np.float32)
    sent, keep, _ = schedule(force, op, predictor, window, k, a, heartbeat)
    drop = np.asarray(drop, bool) & sent
    drop[:window] = False                # the window's fill is delivered, as offline
    log, n_sent, stats = with_peer(
        {"force": force, "drop": drop, "sent": sent, "keepalive": keep}, predictor, window,
        lambda sock, t0: operate_coded(sock, op, predictor, restorer, window, heartbeat, t0,
                                       slack_s))
    off = _replay(log["shown"][:window], n, op, predictor, restorer, window, heartbeat,
                  log["arrived"], log["values"], log["packets"], log["keepalive"])
    on = stream_metrics(log["shown"], force, sent, 1000.0, window, k_jnd, a)
    offm = stream_metrics(off, force, sent, 1000.0, window, k_jnd, a)
    rx = log["receiver"]
    return {"ticks": n, "sent": int(n_sent), "scheduled": int(sent.sum()),
            "received": int(log["arrived"].sum()),
            "dropped_by_emulator": int(stats.get("dropped", 0)),
            "deadline_misses": int((sent & ~drop & ~log["arrived"]).sum()),
            "detected": int(rx.detected.sum()) if rx is not None else 0,
            "rate_hz": on["rate_hz"], "reduction": on["reduction"],
            "perceptual_error": on["perceptual_error"],
            "offline_perceptual_error": offm["perceptual_error"],
            "outage_ms_p99": on["outage_ms_p99"],
            "online_equals_offline": bool(np.array_equal(log["shown"], off)),
            "datagrams": log["counts"]}
