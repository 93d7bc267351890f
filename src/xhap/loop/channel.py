"""The link inside the teleoperation loop: what the operator feels and what the far side acts on.

The worlds close the loop in :func:`xhap.traces.simulator.run_loop`: per 1 ms tick the operator
feels a force, the human reacts through arm and device, and the far side answers a command
with a new force. A channel sits between the two sides (``felt`` and ``command``, called once
per tick in that order):

* :class:`PerfectChannel`: d samples each way, nothing lost: the loop the built-in sessions are
  simulated in (the same functions, so a run through it equals them bit for bit).
* :class:`LinkChannel`: each direction delayed by its own number of samples and lost by its own
  draws of a loss model. The backward stream (:mod:`.backward`: a packet per tick with the
  operator's receiver on it, or the deadband-coded stream) gives the force to display, and the
  device shows it saturated at its peak force. The forward command packet (position, velocity)
  of tick i - d_fwd is delivered or lost; while they are lost the far side acts on what its
  command policy makes of the last one received (:data:`~.control.COMMANDS`: ``hold``, the
  default, or ``extrapolate``). A passivity controller (:data:`~.control.PASSIVITY`) sits at
  both ports.
"""

from __future__ import annotations

import math

import numpy as np

from ..traces.simulator import _felt
from .backward import RawBackward
from .control import COMMANDS, PASSIVITY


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
    """A lossy, delayed link each way.

    Args:
        n: ticks of the session.
        d_back, d_fwd: one-way delays in samples (>= 1 backward: the operator's state of the
            packet's tick must be known when it is restored).
        fmax: the device's peak force (N).
        lost_back, lost_fwd: [n] bool, the packets of each direction that are lost (by the
            tick they were sent at).
        estimator, window: the operator's receiver on the raw backward stream and its window
            (:class:`~.backward.RawBackward`; unused when ``backward`` is given).
        passivity: a registered passivity controller (``none``, ``tdpa``).
        dt: the tick (s).
        command: a registered command policy (``hold``, ``extrapolate``).
        backward: the backward stream (:mod:`.backward`; default a packet per tick restored by
            ``restorer``).
        horizon_ms: the ``extrapolate`` policy's longest dead reckoning.

    After the run: ``shown`` [n, 3] (the stream's force for the sample due at each tick,
    before saturation and gating), ``felt_log`` [n, 3], ``vel_remote`` [n, 3] (the velocity of
    the position the far side acted on), ``lost_backward`` and ``lost_forward`` [n] (a packet
    due at each tick was lost), ``ctl`` (the passivity controller and its logs), ``back`` (the
    backward stream, with ``sent`` [n] by sending tick).
    """

    def __init__(self, n: int, d_back: int, d_fwd: int, fmax: float, lost_back, lost_fwd,
                 estimator, window: int, passivity: str = "none", dt: float = 1e-3,
                 command: str = "hold", backward=None, horizon_ms: float = 20.0):
        if d_back < 1 or d_fwd < 0:
            raise ValueError(f"delays must be >= 1 (backward) and >= 0 samples, got "
                             f"{d_back}, {d_fwd}")
        self.n, self.db, self.df, self.fmax = n, int(d_back), int(d_fwd), float(fmax)
        self.lost_b = np.asarray(lost_back, bool)
        self.lost_f = np.asarray(lost_fwd, bool)
        self.back = backward if backward is not None else RawBackward(self.lost_b, estimator,
                                                                      window)
        self.ctl = PASSIVITY.get(passivity)(n, float(dt), self.fmax)
        self.policy = COMMANDS.get(command)(float(dt), horizon_ms)
        self.dt = float(dt)
        self.shown = np.zeros((n, 3))
        self.felt_log = np.zeros((n, 3))
        self.vel_remote = np.zeros((n, 3))
        self.lost_backward = np.zeros(n, bool)
        self.lost_forward = np.zeros(n, bool)
        self.box = np.full(n, np.nan)     # where the human saw the box (run_loop writes it)
        self._last = 0                    # the last command received (its tick)
        self._op = np.zeros(6, np.float32)
        self._q = np.zeros(3)             # the position the far side acted on last tick
        self._none = passivity == "none"

    def felt(self, i, force, pos, vel, enabled):
        j = i - self.db
        out = (0.0, 0.0, 0.0)
        if j >= 0:
            self._op[:3], self._op[3:] = pos[j], vel[j]
            shown, lost, arrived = self.back.step(j, force, self._op)
            self.shown[i] = shown
            self.lost_backward[i] = lost
            if arrived:
                self.ctl.got_backward(j)
            if enabled:
                out = saturate(shown, self.fmax)
        if not self._none:
            f = self.ctl.operator(i, np.array(out), vel[i - 1] if i else np.zeros(3))
            out = tuple(float(x) for x in f)
        self.felt_log[i] = out
        return out

    def command(self, i, pos, vel, force):
        j = i - self.df
        if j >= 0:
            if self.lost_f[j]:
                self.lost_forward[i] = True
            else:
                self._last = j
                self.ctl.got_forward(j)
        q, v = self.policy(max(j, 0), self._last, pos, vel)
        if i == 0:
            self._q = np.array(q, float)
        if not self._none:
            q, v = self.ctl.remote(i, q, v, self._q, force[i - 1] if i else np.zeros(3))
        # the velocity of the position the far side acts on (what moves the environment)
        self.vel_remote[i] = (np.asarray(q, float) - self._q) / self.dt
        self._q = np.array(q, float)
        return q, v
