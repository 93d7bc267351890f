"""Perceptually coded haptic streams (IEEE 1918.1.1-style deadband), simulated sample by sample
with the loss and the receiver's restoration on top.

One simulator covers both codecs. The sender keeps a replica of what the receiver displays,
*assuming every packet arrives*, and the same predictor as the receiver:

* each sample t it predicts ``p = predictor(displayed[t-L .. t-1], operator[t-L+1 .. t])``;
* it sends the true force F[t] when ``|F[t] - p| > k |p| + a`` (vector norms; ``k`` the Weber
  fraction, ``a`` the floor in N where Weber's law fails near 0 N), when ``heartbeat`` samples
  have passed since its last packet (a keep-alive with the current value), and for the first
  ``L`` samples (the receiver's window fills; taken as delivered); every packet has the next
  sequence number;
* the displayed value is F[t] where a packet arrives and ``p`` elsewhere.

With the zero-order hold as predictor, ``p`` is the last value sent and this is plain deadband
coding (Hinterseer et al., IEEE TSP 2008): ``codec.model = "deadband"``. With any other
registered receiver it is predictive coding (``"predictive"``). The sender must know the
operator's states up to t (they travel on the forward channel, which we take as lossless and
in time); without them its replica and the receiver's display part even without a loss.

Losses fall on *transmitted* packets at their transmission time: ``lost[t]`` is the link's
draw for sample t (the streamed loss model, so when a packet is sent matters). The receiver
cannot see a loss until the next packet arrives with a sequence gap, or until a keep-alive is
overdue (nothing for more than ``heartbeat`` samples); until then it displays its predictor's
value (the hold, for deadband), from then on the restoring receiver's (``restorer``, default
the predictor), autoregressively from its last good state, until a packet arrives. Without
feedback the sender cannot know that the two sides parted, so a keep-alive (flagged as one in
the packet) restarts both predictors' windows flat at its value: after a loss the two agree
again at the first keep-alive that arrives (the hold reads only the last value, so deadband is
unchanged). A packet that arrives after a gap restarts the receiver's window the same way. A
prediction that is not finite is replaced by the hold, on both sides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..handover import of


@dataclass
class Coded:
    """The outcome of coding S streams of T samples.

    Attributes:
        displayed: [S, T, 3] what the receiver renders (N).
        sent: [S, T] bool, a packet leaves the sender at t.
        arrived: [S, T] bool, it reaches the receiver (sent and not lost).
        detected: [S, T] bool, the receiver learns at t that something was lost (a sequence
            gap on an arrival, or an overdue keep-alive).
        restoring: [S, T] bool, the receiver displays the restorer's estimate at t.
        keepalive: [S, T] bool, the packet sent at t is a keep-alive (flagged as one).
    """

    displayed: np.ndarray
    sent: np.ndarray
    arrived: np.ndarray
    detected: np.ndarray
    restoring: np.ndarray
    keepalive: np.ndarray | None = None


def heartbeat_samples(heartbeat_ms: float, rate_hz: float) -> int:
    """The keep-alive period in samples of a stream sampled at ``rate_hz``: ``codec.heartbeat_ms``
    is a time, the coder counts samples (20 ms is 20 samples at 1 kHz, 10 at 500 Hz, 40 at
    2 kHz); at least one sample."""
    if not (rate_hz > 0 and np.isfinite(rate_hz)):
        raise ValueError(f"a sampling rate must be positive and finite, got {rate_hz!r}")
    return max(1, int(round(float(heartbeat_ms) * float(rate_hz) / 1000.0)))


def _finite(pred, fallback) -> np.ndarray:
    """A predictor's estimates, with the hold where one is not finite (an unstable
    extrapolation must not poison every later window)."""
    pred = np.asarray(pred, np.float32)
    bad = ~np.isfinite(pred).all(axis=1)
    return np.where(bad[:, None], fallback, pred) if bad.any() else pred


def _send(f, p, k, a):
    """[S] whether |f - p| > k |p| + a (norms over the 3 axes)."""
    return np.linalg.norm(f - p, axis=1) > k * np.linalg.norm(p, axis=1) + a


def code(force: np.ndarray, operator: np.ndarray, predictor, window: int, k, a: float = 0.02,
         heartbeat: int = 20, lost: np.ndarray | None = None, restorer=None,
         k_vel: float = 0.0) -> Coded:
    """Code S streams sample by sample; see :func:`_code` for the arguments. An unstable
    predictor may overflow on its way to a non-finite estimate (then replaced by the hold):
    numpy's overflow warnings are silenced here, not errors."""
    with np.errstate(over="ignore", invalid="ignore"):
        return _code(force, operator, predictor, window, k, a, heartbeat, lost, restorer,
                     k_vel)


class CodedReceiver:
    """The receiver of S coded streams, one sample at a time: what the offline coder and the
    UDP demo's operator both run (so the two display the same forces for the same arrivals).

    Per sample t: :meth:`window` is what its predictor reads (the last L displayed values,
    restarted flat on a resync); the caller predicts ``est`` from it and hands the sample's
    arrivals to :meth:`step`, which detects losses, restores, and records the display."""

    def __init__(self, first: np.ndarray, T: int, heartbeat: int, restorer=None,
                 handover=None):
        """``first``: [S, L, 3] the window's fill (taken as delivered); T: samples;
        ``handover`` (:mod:`xhap.handover`; None: none): after n samples of
        restoring, the display moves to the last force received (the window keeps the
        estimates)."""
        S, L, _ = first.shape
        self.L, self.heartbeat, self.restorer = L, int(heartbeat), restorer
        self.handover = handover or of(None)
        self.run = np.zeros(S, np.int64)           # samples restored since the loss was known
        self.held = np.array(first[:, -1], np.float32)    # the last force received
        self.disp = np.zeros((S, T, 3), np.float32)
        self.disp[:, :L] = first
        self.hist = self.disp.copy()
        self.arrived = np.zeros((S, T), bool)
        self.arrived[:, :L] = True
        self.detected = np.zeros((S, T), bool)
        self.restoring = np.zeros((S, T), bool)
        self.got = np.full(S, L - 1)            # the last arrival
        self.seen_seq = np.full(S, L - 1)       # and its sequence number
        self.knows = np.zeros(S, bool)          # a loss detected, not yet resynced

    def window(self, t: int) -> np.ndarray:
        return self.hist[:, t - self.L:t]

    def step(self, t: int, est: np.ndarray, arr: np.ndarray, value: np.ndarray,
             seq: np.ndarray, keepalive: np.ndarray, operator: np.ndarray) -> np.ndarray:
        """Sample t: ``est`` [S, 3] the predictor's estimate from :meth:`window`; ``arr`` [S]
        a packet arrived, with ``value`` [S, 3], sequence number ``seq`` [S] and its
        keep-alive flag; ``operator`` [S, L, 6] the operator window (for the restorer).
        Returns the displayed forces [S, 3]."""
        self.arrived[:, t] = arr
        gap = arr & (seq > self.seen_seq + 1)                  # a sequence gap on arrival
        overdue = ~arr & (t - self.got > self.heartbeat)       # a keep-alive missed
        self.detected[:, t] = (gap | overdue) & ~self.knows    # when it learns of a loss
        self.knows = (self.knows | overdue) & ~arr
        if self.knows.any() and self.restorer is not None:
            est = np.where(self.knows[:, None], _finite(
                self.restorer.predict(self.window(t), operator), self.hist[:, t - 1]), est)
        self.restoring[:, t] = self.knows
        kept = np.where(arr[:, None], value, est)
        shown = kept
        if self.handover.active:
            self.run = np.where(self.knows, self.run + 1, 0)
            if self.knows.any():
                shown = np.where(arr[:, None], value, self.handover.show(
                    np.asarray(est, np.float32), self.held, self.run))
            self.held = np.where(arr[:, None], value, self.held)
        self.disp[:, t] = shown
        self.hist[:, t] = kept
        flat = gap | (arr & keepalive)          # resynced after a loss, or a keep-alive
        if flat.any():
            self.hist[flat, t - self.L:t] = value[flat][:, None]
        self.got = np.where(arr, t, self.got)
        self.seen_seq = np.where(arr, seq, self.seen_seq)
        return shown


def _code(force: np.ndarray, operator: np.ndarray, predictor, window: int, k, a: float = 0.02,
          heartbeat: int = 20, lost: np.ndarray | None = None, restorer=None,
          k_vel: float = 0.0) -> Coded:
    """Code S streams sample by sample (batched across the streams).

    Args:
        force: [S, T, 3] true forces (N); operator: [S, T, 6] positions and velocities.
        predictor: an estimator (``predict(force [B, L, 3], operator [B, L, 6]) -> [B, 3]``).
        window: its L. k: the Weber fraction, a float or [S] (one per stream).
        heartbeat: the keep-alive period in *samples* (:func:`heartbeat_samples` converts
            ``codec.heartbeat_ms``).
        lost: [S, T] bool, the link's loss draw per sample (None: no loss).
        restorer: the receiver's estimator once it knows of a loss (None: the predictor).
        k_vel: velocity-adaptive deadband (Kammerl et al. 2010: the just-noticeable force
            change grows with the operator's speed), ``k + k_vel |v|`` with |v| in m/s.
    """
    force = np.asarray(force, np.float32)
    operator = np.asarray(operator, np.float32)
    S, T, _ = force.shape
    L = int(window)
    k = np.broadcast_to(np.asarray(k, np.float64), (S,))
    speed = np.linalg.norm(operator[:, :, 3:6], axis=2)
    lossy = lost is not None and bool(np.any(lost))
    rep = np.zeros_like(force)            # the sender's replica of the display
    rep[:, :L] = force[:, :L]
    disp = rep.copy()                     # the display, when nothing is lost
    sent = np.zeros((S, T), bool)
    sent[:, :L] = True
    keep = np.zeros((S, T), bool)         # the keep-alives among them
    last = np.full(S, L - 1)              # the sender's last packet
    seq = np.full(S, L - 1)               # and its sequence number
    rest = restorer if restorer is not None and restorer is not predictor else None
    rx = (CodedReceiver(force[:, :L], T, heartbeat, rest,
                        of(restorer if restorer is not None else predictor))
          if lossy else None)
    for t in range(L, T):
        o = operator[:, t - L + 1:t + 1]
        p = _finite(predictor.predict(rep[:, t - L:t], o), rep[:, t - 1])
        if lossy:                       # the receiver predicts again only where it has parted
            rw = rx.window(t)
            apart = np.any(rw != rep[:, t - L:t], axis=(1, 2))
            est = p.copy()
            if apart.any():
                est[apart] = _finite(predictor.predict(rw[apart], o[apart]),
                                     rx.hist[apart, t - 1])
        kt = k + k_vel * speed[:, t]
        upd = _send(force[:, t], p, kt, a)
        ka = ~upd & (t - last >= heartbeat)           # a keep-alive (flagged in the packet)
        s = upd | ka
        sent[:, t], keep[:, t] = s, ka
        rep[:, t] = np.where(s[:, None], force[:, t], p)
        if ka.any():                    # both sides restart their windows flat at it
            rep[ka, t - L:t] = force[ka, t][:, None]
        last = np.where(s, t, last)
        seq = seq + s
        if not lossy:                   # the receiver is the replica
            disp[:, t] = rep[:, t]
            continue
        rx.step(t, est, s & ~lost[:, t], force[:, t], seq, ka, o)
    if not lossy:
        z = np.zeros((S, T), bool)
        return Coded(disp, sent, sent.copy(), z, z.copy(), keep)
    return Coded(rx.disp, sent, rx.arrived, rx.detected, rx.restoring, keep)
