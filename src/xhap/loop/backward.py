"""The backward (force) stream of the loop: what reaches the operator of the far side's force.

Three streams, one interface: ``step(j, force, operator)`` handles the sample of tick j (due
at the operator d_back ticks later) and returns ``(shown, lost, arrived)``: the force to
display before saturation, whether a packet sent for it was lost, whether one arrived (the
passivity controller takes the energy figure it carries).

* :class:`RawBackward`: a packet every tick; a lost one restored by the receiver as the
  streaming :class:`~xhap.realtime.Restorer` restores it (its window holds the float32 forces,
  as on the wire, and the operator's own states of each packet's tick). A delivered force is
  shown as computed (float64), so that a link that loses nothing equals the perfect one
  exactly.
* :class:`DeadbandBackward`: the coded stream of :mod:`xhap.codec` (deadband, IEEE 1918.1.1
  style): the far side sends a force when it leaves the deadband of the last one it sent
  (|F - F_sent| > k |F_sent| + a), a keep-alive after ``heartbeat`` samples of silence, and,
  with ``ack``, the current value again when the acknowledgment shows its last packet lost.
  The operator side is the codec's :class:`~xhap.codec.stream.CodedReceiver`: it holds the
  last force received until it learns of a loss (a sequence gap, an overdue keep-alive), and
  from then on shows its restorer's estimate until a packet arrives.
* :class:`PredictiveBackward`: the same against a predictor's estimate instead of the last
  force sent (predictive coding).

The acknowledgment (``codec.ack``): each forward command packet carries the sequence number of
the last backward packet the operator had received at its tick. The far side reads it from
the newest command it has received; when its own last packet should have arrived by then (sent
at least d_back ticks before that command left) and the acknowledged number is below it, that
packet was lost, and it sends the current value again, flagged like a keep-alive (both sides
restart their predictors' windows flat at it): a lost update is known one round trip after it
was sent, instead of at the next keep-alive.
"""

from __future__ import annotations

import math

import numpy as np

from ..codec.stream import CodedReceiver, _finite, _send
from ..handover import of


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
        self.sent = np.zeros(n, bool)             # by sample, as the coded streams count
        self.f = np.zeros((n, 3), np.float32)     # the window: received, or estimated (f32)
        self.o = np.zeros((n, 6), np.float32)     # the operator's states by sample
        self.filled = False
        self.received = self.estimated = self.zeros = 0
        self.handover = of(estimator)
        self._run, self._hold = 0, None          # losses since the last force received

    def step(self, j, force, op):
        self.o[j] = op
        self.sent[j] = True
        fj = force[j]
        if not self.lost[j] and math.isfinite(fj[0] + fj[1] + fj[2]):
            self.f[j] = fj
            self.received += 1
            if j + 1 >= self.L:
                self.filled = True
            self._run, self._hold = 0, j
            return fj, False, True
        self._run += 1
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
        if self.handover.active:
            return self.handover.show1(self.f[j].copy(), self.f[self._hold],
                                       self._run), True, False
        return self.f[j].copy(), True, False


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
        self._sack_k = -1                          # the tick of the command that carried it
        self._n = n
        self._ops = np.zeros((n, 6), np.float32)   # the operator states by sample

    def _nack(self, j) -> bool:
        """Whether the far side, deciding sample j, knows its last packet lost: the newest
        command it has received (k = j - d_fwd if that one arrived) acknowledges less than
        the packet's number, and that command left at least d_back ticks after the packet
        (so the packet, had it arrived, would be acknowledged in it)."""
        k = j - self.df
        if k >= 0 and not self.lost_fwd[k]:
            self._sack, self._sack_k = int(self.seen[k]), k
        return (self.ack and self._tick >= 0 and self._tick + self.db <= self._sack_k
                and self._sack < self.seq)

    def _decide(self, j, upd: bool) -> tuple[bool, bool]:
        """The sender's decision for sample j given its coder's ``upd`` (the force left the
        deadband): (send, flagged like a keep-alive). A resend on a negative acknowledgment
        is flagged like a keep-alive; a packet sent takes the next sequence number."""
        nack = self._nack(j)
        ka = not upd and not nack and j - self._tick >= self.hb
        if nack and not upd:
            self.resent[j] = ka = True
        s = upd or nack or ka
        if s:
            self.sent[j], self._tick = True, j
            self.seq += 1
        return s, ka

    def step(self, j, force, op):
        f = np.asarray(force[j], float)
        self._ops[j] = op
        L = self.L
        if j < L:                              # the window fills: taken as delivered
            self.sent[j], self._val, self._tick = True, f, j
            self.seq += 1
            if j == L - 1:
                self.rx = CodedReceiver(np.asarray(force[:L], np.float32)[None], self._n,
                                        self.hb, self.est, of(self.est))
                self.rx.seen_seq[:] = self.seq
            self._note(j)
            return f, False, True
        dv = f - self._val
        s, ka = self._decide(j, math.sqrt(dv @ dv) > self.k * math.sqrt(self._val @ self._val)
                             + self.a)
        if s:
            self._val = f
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


class Plausible:
    """An estimator whose estimates beyond ``bound`` N on an axis (``data.max_force_n``) or not
    finite are replaced by the hold (the window's last force): an autoregressive predictor
    that runs away (ridge's can reach 1e12 N within a keep-alive period) must not fill the
    coded stream's windows with forces no sensor measures. Both sides of the loop's coded
    stream predict through it, so they stay alike."""

    def __init__(self, estimator, bound: float):
        self.estimator, self.bound = estimator, float(bound)
        self.window = getattr(estimator, "window", None)
        self.handover = of(estimator)

    def predict(self, force, operator):
        out = np.asarray(self.estimator.predict(force, operator), np.float32)
        bad = ~(np.abs(out) <= self.bound).all(axis=1)
        if bad.any():
            out = np.where(bad[:, None], np.asarray(force, np.float32)[:, -1], out)
        return out


class PredictiveBackward(DeadbandBackward):
    """Predictive coding in the loop: both sides run the same predictor on what the receiver
    displays, and the far side sends a force when it leaves the deadband of the prediction
    (|F - p| > k |p| + a), as :func:`xhap.codec.stream.code` does.

    The predictor reads the operator's states, which reach the far side one forward delay
    late and may be lost: its window for sample j is the newest L commands the far side can
    hold, the operator's states of ticks j-d_fwd-L+1 .. j-d_fwd (the state of tick 0 before the
    first arrives). The far side predicts from the commands it received (the last one held
    over a lost one); the operator side from its own states of those ticks, as sent. They
    differ only while a lost command is inside the window (at most L samples after it), and a
    keep-alive restarts both windows of forces (tested: over a perfect link the far side sends
    exactly what the offline coder sends on the same streams).

    Args beyond :class:`DeadbandBackward`'s: ``predictor`` (an estimator; its window is L);
    ``estimator`` is the operator's restorer once it knows of a loss.
    """

    def __init__(self, lost, estimator, window: int, k: float, a: float, heartbeat: int,
                 ack: bool, d_back: int, d_fwd: int, lost_fwd, predictor):
        super().__init__(lost, estimator, window, k, a, heartbeat, ack, d_back, d_fwd,
                         lost_fwd)
        n = self._n
        self.pred = predictor
        self.rep = np.zeros((n, 3), np.float32)    # the far side's replica of the display
        self.so = np.zeros((n, 6), np.float32)     # the commands as the far side holds them
        self.ro = np.zeros((n, 6), np.float32)     # the same ticks' states, as sent
        self.kf = np.array([self.k])

    def _views(self, j):
        """The operator window of sample j on both sides (see the class docstring)."""
        k = j - self.df
        own = self._ops[max(k, 0)]
        self.ro[j] = own
        self.so[j] = own if k <= 0 or not self.lost_fwd[k] else self.so[j - 1]

    def step(self, j, force, op):
        f32 = np.asarray(force[j], np.float32)
        self._ops[j] = op
        self._views(j)
        L = self.L
        if j < L:                              # the window fills: taken as delivered
            self.rep[j] = f32
            return super().step(j, force, op)
        rw, so = self.rep[None, j - L:j], self.so[None, j - L + 1:j + 1]
        p = _finite(self.pred.predict(rw, so), self.rep[None, j - 1])
        s, ka = self._decide(j, bool(_send(f32[None], p, self.kf, self.a)[0]))
        self.rep[j] = f32 if s else p[0]
        if ka:                                 # both sides restart their windows flat at it
            self.rep[j - L:j] = f32
        arr = s and not self.lost[j]
        rx = self.rx
        win, ro = rx.window(j), self.ro[None, j - L + 1:j + 1]
        if np.array_equal(win, rw) and np.array_equal(ro, so):
            est = p                            # the receiver's prediction is the replica's
        else:
            est = _finite(self.pred.predict(win, ro), rx.hist[:, j - 1])
        shown = rx.step(j, est, np.array([arr]), f32[None], np.array([self.seq]),
                        np.array([ka]), self._ops[None, j - L + 1:j + 1])
        self._note(j)
        return shown[0].astype(float), bool(s and self.lost[j]), arr
