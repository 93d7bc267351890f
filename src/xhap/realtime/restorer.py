"""Streaming restoration: one ``step`` per 1 ms tick, the offline "deployable" semantics.

    r = Restorer(load("xhap"))
    for each tick:
        f = r.step(force_or_None, operator_state)   # force [3] if the packet arrived in time

The restorer keeps its own ring buffers (the last L forces it rendered, the last L operator
states). A missing packet before the buffer has filled renders zero; afterwards the estimator
predicts from the buffer and the operator states t-L+1 .. t, and the estimate is both rendered
and pushed (autoregressive over consecutive losses); with a hand-over
(:mod:`xhap.handover`) what is rendered deep into a burst moves to the last force
received, and the estimate is still what is pushed. Equal to
``restore_loop(..., mode="deployable").stream`` on a whole trace (tested).

Speculation: with an estimator that splits its forward into ``prepare(force [L, 3],
operator [L-1, 6]) -> ticket`` and ``finish(operator_state [6])`` (the native xhap kernel), the
loop calls ``prepare_next()`` in its slack after rendering a tick; at the next tick a loss then
costs only ``finish``. The result is the same number either way (tested). Without a
``prepare_next`` call, with another estimator, or when something else used the estimator in
between (its ``ticket`` moved on), ``step`` runs the whole ``predict``.
"""

from __future__ import annotations

import numpy as np

from ..handover import of


class Restorer:
    def __init__(self, estimator, window: int | None = None, handover=None):
        """``window``: for estimators that take any window (default 20); a trained one runs
        with its own, and a different ``window`` is refused. ``handover``
        (:mod:`xhap.handover`; None: the estimator's own): deep into a burst the
        rendered force hands over to the last one received; the window keeps the estimates."""
        from ..estimators.spec import require_window, window_of

        self.estimator = estimator
        self.handover = of(estimator) if handover is None else handover
        self._run = 0                # consecutive losses so far
        self._hold = np.zeros(3, np.float32)     # the last force received
        self.L = require_window(estimator, window) if window else window_of(estimator, 20)
        L = self.L
        # doubled ring buffers: the window is always the contiguous slice [head, head + L)
        self._f = np.zeros((2 * L, 3), np.float32)
        self._o = np.zeros((2 * L, 6), np.float32)
        self._nf = 0                 # forces pushed so far
        self._no = 0                 # operator states pushed so far
        self.filled = False
        self.received = self.estimated = self.zeros = 0
        # forces handed in that were not finite (taken as lost), and estimates that were not
        # finite (the last rendered force shown instead): a rendered force is always finite
        self.rejected = self.nonfinite = 0
        self.can_speculate = hasattr(estimator, "prepare") and hasattr(estimator, "finish")
        self._prepared_for = -1      # the tick (operator states pushed before it) prepared for
        self._ticket = None          # the estimator's ticket of that prepare

    @classmethod
    def best(cls, ds, weights_dir=None, world=None, default_window: int = 20) -> Restorer:
        """A restorer with the estimator that ``ds``'s selection split favours
        (:func:`xhap.evaluation.select_best`)."""
        from ..estimators.loading import load_for
        from ..evaluation import select_best

        name, _ = select_best(ds, weights_dir, world, default_window)
        est, _ = load_for(name, weights_dir, ds, world)
        return cls(est, None if est.window else default_window)

    def _push(self, buf: np.ndarray, count: int, row) -> None:
        i = count % self.L
        buf[i] = row
        buf[i + self.L] = row

    def _window(self, buf: np.ndarray, count: int) -> np.ndarray:
        start = count % self.L          # oldest of the last L pushes
        return buf[start:start + self.L]

    def step(self, force, operator_state) -> np.ndarray:
        """Render the force of this tick; ``force`` None means the packet is lost or late (a
        force that is not finite is taken as lost). The result is always finite."""
        self._push(self._o, self._no, operator_state)
        self._no += 1
        if force is not None and not np.isfinite(force).all():
            self.rejected += 1
            force = None
        if force is not None:
            out = np.array(force, np.float32)
            self._push(self._f, self._nf, out)
            self._nf += 1
            if self._nf >= self.L:
                self.filled = True
            self.received += 1
            self._run, self._hold = 0, out.copy()
            return out
        self._run += 1
        if not self.filled:
            out = np.zeros(3, np.float32)
            self.zeros += 1
        elif (self._prepared_for == self._no - 1
              and getattr(self.estimator, "ticket", None) == self._ticket):
            out = np.array(self.estimator.finish(self._o[(self._no - 1) % self.L]), np.float32)
            self.estimated += 1
        else:
            win = self._window(self._f, self._nf)[None]
            ops = self._window(self._o, self._no)[None]
            # a copy: the result is pushed into the ring buffer that the window views
            out = np.array(self.estimator.predict(win, ops)[0], np.float32)
            self.estimated += 1
        if self.filled and not np.isfinite(out).all():      # hold the last rendered force
            self.nonfinite += 1
            out = self._f[(self._nf - 1) % self.L].copy()
        self._push(self._f, self._nf, out)
        self._nf += 1
        if self.filled and self.handover.active:
            return self.handover.show1(out, self._hold, self._run)
        return out

    def prepare_next(self) -> bool:
        """Prepare the estimate of the next tick (call it in the slack after ``step``); True if
        something was prepared (a speculating estimator and a full buffer)."""
        if not (self.can_speculate and self.filled and self._nf == self._no):
            return False
        win = self._window(self._f, self._nf)
        prefix = self._window(self._o, self._no)[1:]      # operator states t-L+1 .. t-1
        self._ticket = self.estimator.prepare(win, prefix)
        self._prepared_for = self._no
        return True
