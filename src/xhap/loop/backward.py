"""The backward (force) stream of the loop: what reaches the operator of the far side's force.

Two streams, one interface: ``step(j, force, operator)`` handles the sample of tick j (due at
the operator d_back ticks later) and returns ``(shown, lost, arrived)``: the force to display
before saturation, whether a packet sent for it was lost, whether one arrived (the passivity
controller takes the energy figure it carries).

* :class:`RawBackward`: a packet every tick; a lost one restored by the receiver through the
  streaming :class:`~xhap.realtime.Restorer` (its window holds the float32 forces, as on the
  wire, and the operator's own states of each packet's tick). A delivered force is shown as
  computed (float64), so that a link that loses nothing equals the perfect one exactly.
* :class:`DeadbandBackward`: the coded stream of :mod:`xhap.codec` (deadband, IEEE 1918.1.1
  style): the far side sends a force when it leaves the deadband of the last one it sent
  (|F - F_sent| > k |F_sent| + a), a keep-alive after ``heartbeat`` samples of silence, and,
  with ``ack``, the current value again when the acknowledgment shows its last packet lost.
  The operator side is the codec's :class:`~xhap.codec.stream.CodedReceiver`: it holds the
  last force received until it learns of a loss (a sequence gap, an overdue keep-alive), and
  from then on shows its restorer's estimate until a packet arrives.

The acknowledgment (``codec.ack``): each forward command packet carries the sequence number of
the last backward packet the operator had received at its tick. The far side reads it from
the newest command it has received; when its own last packet should have arrived by then (sent
at least d_back ticks before that command left) and the acknowledged number is below it, that
packet was lost, and it sends the current value again: a lost update is known one round trip
after it was sent, instead of at the next keep-alive.
"""

from __future__ import annotations

import math

import numpy as np

from ..codec.stream import CodedReceiver


class RawBackward:
    """A packet every tick (see the module's docstring). ``lost``: [n] bool by sending tick.

    The receiver runs as the streaming :class:`~xhap.realtime.Restorer` does (tested equal to
    it), on the session's arrays instead of its ring buffers: every tick adds one force to the
    history (the one received, or the estimate, or 0 before the window has filled), so the
    window of a lost sample j is the history's rows j-L..j-1 and the operator's rows
    j-L+1..j; the estimator runs only for a lost packet. A force that is not finite is taken as
    lost; an estimate that is not finite shows the last force instead."""

    def __init__(self, lost, estimator, window: int):
        self.lost = np.asarray(lost, bool)
        n = self.lost.size
        self.est, self.L = estimator, int(window)
        self.sent = np.ones(n, bool)
        self.f = np.zeros((n, 3), np.float32)     # the history: what was shown, as float32
        self.o = np.zeros((n, 6), np.float32)     # the operator's states by sample
        self.filled = False
        self.received = self.estimated = self.zeros = 0

    def step(self, j, force, op):
        self.o[j] = op
        fj = force[j]
        if not self.lost[j] and math.isfinite(fj[0] + fj[1] + fj[2]):
            self.f[j] = fj
            self.received += 1
            if j + 1 >= self.L:
                self.filled = True
            return fj, False, True
        if not self.filled:
            self.zeros += 1
            return self.f[j], True, False             # zeros
        L = self.L
        out = np.asarray(self.est.predict(self.f[None, j - L:j], self.o[None, j - L + 1:j + 1])
                         [0], np.float32)
        self.estimated += 1
        if not np.isfinite(out).all():                # hold the last force shown
            out = self.f[j - 1]
        self.f[j] = out
        return self.f[j].copy(), True, False

    def acked(self, i: int) -> int:
        return 0


class DeadbandBackward:
    """Deadband coding with loss detection, restoration and an optional acknowledgment.

    Args:
        lost: [n] bool, the link's draw for a packet sent at each tick (a tick that sends
            nothing loses nothing).
        estimator: the operator's restorer once it knows of a loss (None: keep holding).
        window: its L (the first L samples are taken as delivered: the window fills).
        k, a: the deadband (Weber fraction, floor in N: ``codec.k``, ``codec.a_n``).
        heartbeat: the keep-alive period in samples.
        ack: resend on a negative acknowledgment (see the module's docstring).
        d_back, d_fwd: the one-way delays (samples); lost_fwd: [n] the forward losses.
    """

    def __init__(self, lost, estimator, window: int, k: float, a: float, heartbeat: int,
                 ack: bool, d_back: int, d_fwd: int, lost_fwd):
        self.lost = np.asarray(lost, bool)
        n = self.lost.size
        self.est, self.L = estimator, int(window)
        self.k, self.a, self.hb = float(k), float(a), int(heartbeat)
        self.ack, self.db, self.df = bool(ack), int(d_back), int(d_fwd)
        self.lost_fwd = np.asarray(lost_fwd, bool)
        self.sent = np.zeros(n, bool)
        self.resent = np.zeros(n, bool)            # sent because of a negative ack
        self.seen = np.full(n, -1, np.int64)       # the operator's last seq, by its tick
        self.rx = None
        self._val = np.zeros(3)                    # the sender's last value sent
        self._tick = -1                            # its tick
        self.seq = -1                              # its sequence number
        self._sack = -1                            # the ack the sender knows
        self._n = n
        self._ops = np.zeros((n, 6), np.float32)   # the operator states by sample

    def acked(self, i: int) -> int:
        """The sequence number forward packet i carries."""
        return int(self.seen[i])

    def _send(self, j, f) -> tuple[bool, bool]:
        """The sender's decision for sample j: (send, keep-alive)."""
        k = j - self.df                        # the newest command the far side can have
        if k >= 0 and not self.lost_fwd[k]:
            self._sack = int(self.seen[k])
        nack = (self.ack and self._tick >= 0 and self._tick + self.db <= k
                and self._sack < self.seq)
        dv = f - self._val
        upd = math.sqrt(dv @ dv) > self.k * math.sqrt(self._val @ self._val) + self.a
        ka = not upd and not nack and j - self._tick >= self.hb
        if nack and not upd:
            self.resent[j] = True
        return upd or nack or ka, ka

    def step(self, j, force, op):
        f = np.asarray(force[j], float)
        self._ops[j] = op
        L = self.L
        if j < L:                              # the window fills: taken as delivered
            self.sent[j], self._val, self._tick = True, f, j
            self.seq += 1
            if j == L - 1:
                self.rx = CodedReceiver(np.asarray(force[:L], np.float32)[None], self._n,
                                        self.hb, self.est)
                self.rx.seen_seq[:] = self.seq
            self._note(j)
            return f, False, True
        s, ka = self._send(j, f)
        if s:
            self.sent[j], self._val, self._tick = True, f, j
            self.seq += 1
        arr = s and not self.lost[j]
        rx = self.rx
        hold = rx.hist[:, j - 1]                    # the deadband's predictor: the hold
        shown = rx.step(j, hold, np.array([arr]), f.astype(np.float32)[None],
                        np.array([self.seq]), np.array([ka]), self._ops[None, j - L + 1:j + 1])
        self._note(j)
        return shown[0].astype(float), bool(s and self.lost[j]), arr

    def _note(self, j):
        """What the operator has received by tick j + d_back (the ack of its command)."""
        i = j + self.db
        if i < self._n:
            self.seen[i] = self.seq if self.rx is None else int(self.rx.seen_seq[0])
