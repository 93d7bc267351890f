"""The operator's packet bookkeeping, independent of sockets: which datagram is used at which
tick, and why each of the others is not (:class:`Counters`), against the sender's clock as the
operator estimates it (:class:`Clock`). :func:`xhap.realtime.teleop.operate` runs it on a UDP
socket; the fuzz and fault tests run it directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import wire

TICK_S = 1e-3


@dataclass
class Counters:
    """Every datagram the operator received falls in exactly one of the first nine counts."""

    datagrams: int = 0
    malformed: int = 0     # not a packet (size, checksum, magic), or a force not finite or
    #                        beyond the physical bound
    foreign: int = 0       # a valid packet from another source than the synchronised peer
    stale: int = 0         # sequence beyond the session, or (without a clock) far ahead
    duplicate: int = 0
    inconsistent: int = 0  # its timing disagrees with the synchronised clock by more than the
    #                        tolerance (a forged far-future packet, a jump of the stream)
    unsynced: int = 0      # valid, but arrived before the clock was fixed and not part of the
    #                        run that fixed it
    late: int = 0          # arrived after its tick's deadline
    accepted: int = 0      # valid, new, in time (used at its tick)
    pending: int = 0       # valid, early, still waiting for its tick when the run ended

    def accounted(self) -> int:
        return (self.malformed + self.foreign + self.stale + self.duplicate
                + self.inconsistent + self.unsynced + self.late + self.accepted + self.pending)


class Clock:
    """The operator's estimate of the sender's time origin: sequence number i is due at
    ``t0 + i`` ms (local monotonic clock, the one-way delay included).

    Without a given ``t0`` it is fixed from a run of ``run`` consecutive valid packets of one
    source that arrive paced like the stream (arrival spacing at least half the sequence
    spacing: not a burst of a sender catching up) and whose offsets (arrival - i ms) agree
    within ``tolerance_s``: their median. That source is then the peer. A single packet never
    moves it: a packet more than the tolerance *earlier* than its time is inconsistent (never
    used: a forged far-future packet would otherwise take a real one's tick), one more than the
    tolerance later is simply late. Only when every packet of the peer has disagreed for
    ``resync_s`` (a paced run agreeing among themselves) does the clock follow them: a changed
    route or a restarted sender's clock, not a forged burst.
    """

    def __init__(self, t0: float | None = None, peer=None, run: int = 4,
                 tolerance_s: float = 0.02, resync_s: float = 0.1):
        if run < 2 or not tolerance_s > 0 or resync_s < 0:
            raise ValueError("Clock needs run >= 2, tolerance_s > 0, resync_s >= 0")
        self.t0, self.peer = t0, peer
        self.run, self.tol, self.resync_s = run, tolerance_s, resync_s
        self.resyncs = 0
        self._disagree: list[tuple[int, float]] = []       # (seq, arrival) since agreement

    @property
    def synced(self) -> bool:
        return self.t0 is not None

    def _fits(self, samples) -> float | None:
        """The median offset of (seq, arrival) samples that agree and are paced, else None."""
        if len(samples) < self.run:
            return None
        offs = [a - q * TICK_S for q, a in samples]
        (q0, a0), (q1, a1) = min(samples), max(samples)
        if max(offs) - min(offs) > self.tol or a1 - a0 < 0.5 * (q1 - q0) * TICK_S:
            return None
        return float(np.median(offs))

    def sync(self, samples, source) -> bool:
        """Fix the clock from (seq, arrival) samples of ``source`` if they fit; True if fixed."""
        t0 = self._fits(samples)
        if t0 is None:
            return False
        self.t0 = t0
        if self.peer is None:
            self.peer = source
        return True

    def judge(self, seq: int, arrival: float) -> int:
        """-1: the packet of the peer is too early for the clock (inconsistent), 0: it fits,
        1: later than the tolerance (late). Tracks disagreement for a re-sync."""
        off = arrival - seq * TICK_S
        if abs(off - self.t0) <= self.tol:
            self._disagree.clear()
            return 0
        d = self._disagree
        d.append((seq, arrival))
        if len(d) > 100_000:                     # bounded (a stream disagreeing for minutes)
            del d[:50_000]
        offs = [a - q * TICK_S for q, a in d]
        if max(offs) - min(offs) > self.tol:     # they disagree among themselves too: restart
            d[:] = [(seq, arrival)]
        elif arrival - d[0][1] >= self.resync_s and (t0 := self._fits(d)) is not None:
            self.t0 = t0
            self.resyncs += 1
            d.clear()
        return -1 if off < self.t0 - self.tol else 1


class Receiver:
    """Datagram bookkeeping of the operator side, independent of sockets (fuzz-tested).

    A packet is used only if it is a valid packet (:mod:`.wire`) whose force is finite and
    within ``max_force_n`` on every axis, from the peer, within the session's ticks, new,
    consistent with the clock and not late. ``clock`` None: no timing checks (only a window of
    ``window`` ticks ahead), every source accepted, as in the fuzz tests of the rules."""

    def __init__(self, n_ticks: int, window: int = 10_000, max_force_n: float = 100.0,
                 clock: Clock | None = None):
        self.n, self.window, self.max_force = n_ticks, window, float(max_force_n)
        self.clock = clock
        self.c = Counters()
        self.seen = np.zeros(n_ticks, dtype=bool)
        self.early: dict[int, tuple] = {}
        self._waiting: dict = {}        # source -> [(seq, arrival, force)] before the clock

    def decode(self, data: bytes):
        """(seq, force) of a valid packet with a physical force, else None."""
        try:
            seq, _ts, force = wire.decode(data)
        except wire.BadPacket:
            return None
        if not wire.physical(force, self.max_force):
            return None
        return seq, force

    def handle(self, data: bytes, tick: int, source=None, arrival: float | None = None) -> None:
        """Account for one datagram from ``source`` received at ``arrival`` (monotonic s)
        while the operator is at ``tick``."""
        self.c.datagrams += 1
        got = self.decode(data)
        if got is None:
            self.c.malformed += 1
            return
        seq, force = got
        clk = self.clock
        if clk is not None and clk.peer is not None and source != clk.peer:
            self.c.foreign += 1
            return
        if seq >= self.n or (clk is None and seq > tick + self.window):
            self.c.stale += 1
            return
        if clk is not None and not clk.synced:
            self._wait(seq, force, source, arrival, tick)
            return
        self._place(seq, force, tick, arrival, source)

    def _place(self, seq, force, tick, arrival, source=None) -> None:
        clk = self.clock
        if self.seen[seq]:
            self.c.duplicate += 1
            return
        if clk is not None and arrival is not None and clk.judge(seq, arrival) < 0:
            self.c.inconsistent += 1
            return
        if clk is not None and clk.peer is None:
            clk.peer = source                       # a given t0: the first packet that fits
        self.seen[seq] = True
        if seq < tick:
            self.c.late += 1
            return
        self.early[seq] = force
        self.c.pending += 1

    def _wait(self, seq, force, source, arrival, tick) -> None:
        """Before the clock is fixed: hold the packet among its source's last ``run``."""
        q = self._waiting.setdefault(source, [])
        q.append((seq, arrival, force))
        if len(q) > self.clock.run:
            q.pop(0)
            self.c.unsynced += 1
        if not self.clock.sync([(s, a) for s, a, _ in q], source):
            return
        for src, held in self._waiting.items():
            for s, a, f in held:
                if src == source:
                    self._place(s, f, tick, a, src)
                else:
                    self.c.foreign += 1
        self._waiting.clear()

    def finish(self) -> None:
        """At the end of the run: what still waits for a clock is counted unsynced."""
        self.c.unsynced += sum(len(q) for q in self._waiting.values())
        self._waiting.clear()

    def take(self, tick: int):
        """The force for ``tick`` if it arrived in time, else None."""
        f = self.early.pop(tick, None)
        if f is not None:
            self.c.pending -= 1
            self.c.accepted += 1
        return f
