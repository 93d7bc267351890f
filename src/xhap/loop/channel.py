"""The link inside the teleoperation loop: what the operator feels and what the far side acts on.

The worlds close the loop in :func:`xhap.traces.simulator.run_loop`: per 1 ms tick the operator
feels a force, the human reacts through arm and device, and the far side answers a command
with a new force. A channel sits between the two sides (``felt`` and ``command``, called once
per tick in that order):

* :class:`PerfectChannel`: d samples each way, nothing lost: the loop the built-in sessions are
  simulated in (the same functions, so a run through it equals them bit for bit).
* :class:`LinkChannel`: each direction delayed by its own number of samples and lost by its own
  draws of a loss model. The backward force packet of tick j = i - d_back is delivered or lost;
  the operator's receiver (any receiver through the streaming
  :class:`~xhap.realtime.Restorer`, fed the operator's own states) restores a lost one, and the
  device shows it saturated at its peak force. The forward command packet (position, velocity)
  of tick i - d_fwd is delivered or lost; the far side acts on the last command it received
  (``hold``: its position and velocity as they were sent).

A delivered force is displayed at the loop's own precision (float64; the receiver's window
holds its float32 copy, as on the wire), so that a channel that loses nothing equals the
perfect one exactly.
"""

from __future__ import annotations

import math

import numpy as np

from ..traces.simulator import _felt


def saturate(f, fmax: float) -> tuple[float, float, float]:
    """The device's output: ``f`` scaled down to ``fmax`` in norm (the rule of the worlds)."""
    fx, fy, fz = (float(v) for v in f)
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > fmax:
        sc = fmax / norm
        fx, fy, fz = fx * sc, fy * sc, fz * sc
    return fx, fy, fz


class PerfectChannel:
    """``d`` samples each way, nothing lost (:func:`~xhap.traces.simulator.run_loop`'s own)."""

    def __init__(self, d: int, fmax: float):
        self.d, self.fmax = int(d), float(fmax)

    def felt(self, i, force, pos, vel, enabled):
        return _felt(force, i, self.d, enabled, self.fmax)

    def command(self, i, pos, vel, force):
        k = i - self.d if i >= self.d else 0
        return pos[k], vel[k]


class LinkChannel:
    """A lossy, delayed link each way, with a receiver on the backward stream.

    Args:
        n: ticks of the session.
        d_back, d_fwd: one-way delays in samples (>= 1: the operator's state of the packet's
            tick must be known when it is restored).
        fmax: the device's peak force (N).
        lost_back, lost_fwd: [n] bool, the packets of each direction that are lost (by the
            tick they were sent at).
        restorer: a :class:`~xhap.realtime.Restorer` (its estimator restores a lost force).

    After the run: ``shown`` [n, 3] (the restorer's output for the packet due at each tick,
    before saturation and gating), ``felt`` [n, 3], ``vel_remote`` [n, 3] (the velocity the far
    side acted on), ``lost_backward`` and ``lost_forward`` [n] (the packet due at each tick was
    lost), ``held`` [n] (the far side acted on an older command than its delay gives).
    """

    def __init__(self, n: int, d_back: int, d_fwd: int, fmax: float, lost_back, lost_fwd,
                 restorer):
        if d_back < 1 or d_fwd < 0:
            raise ValueError(f"delays must be >= 1 (backward) and >= 0 samples, got "
                             f"{d_back}, {d_fwd}")
        self.n, self.db, self.df, self.fmax = n, int(d_back), int(d_fwd), float(fmax)
        self.lost_b = np.asarray(lost_back, bool)
        self.lost_f = np.asarray(lost_fwd, bool)
        self.restorer = restorer
        self.shown = np.zeros((n, 3))
        self.felt_log = np.zeros((n, 3))
        self.vel_remote = np.zeros((n, 3))
        self.lost_backward = np.zeros(n, bool)
        self.lost_forward = np.zeros(n, bool)
        self.held = np.zeros(n, bool)
        self._last = 0                    # the last command received (its tick)
        self._op = np.zeros(6, np.float32)

    def felt(self, i, force, pos, vel, enabled):
        j = i - self.db
        out = (0.0, 0.0, 0.0)
        if j >= 0:
            lost = bool(self.lost_b[j])
            self._op[:3], self._op[3:] = pos[j], vel[j]
            est = self.restorer.step(None if lost else force[j], self._op)
            shown = est if lost else force[j]      # a delivered force as computed
            self.shown[i] = shown
            self.lost_backward[i] = lost
            if enabled:
                out = saturate(shown, self.fmax)
        self.felt_log[i] = out
        return out

    def command(self, i, pos, vel, force):
        j = i - self.df
        if j >= 0:
            if self.lost_f[j]:
                self.lost_forward[i] = True
            else:
                self._last = j
        self.held[i] = j >= 0 and self._last != j
        self.vel_remote[i] = vel[self._last]
        return pos[self._last], vel[self._last]
