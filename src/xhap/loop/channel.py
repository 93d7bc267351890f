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
        passivity: ``none``, or ``tdpa``: the time-domain passivity approach of the
            position-force architecture (Ryu, Kwon & Hannaford, IEEE T-RA 20(2) 2004; Artigas
            et al., IROS 2007). Each port observes its cumulative input and output energy; each
            side sends its input energy in its packets, and a side that misses a packet keeps
            the last value it received (a loss makes it more conservative, never less). The
            operator side damps the displayed force along the measured velocity so that the
            energy given to the hand never exceeds the remote's reported input; the remote side
            damps its velocity along the measured force so that the energy given to the
            environment never exceeds the operator's reported input (its position follows the
            damped velocity and catches up with the command when the budget allows). Together
            the channel's energy (:attr:`~.run.LoopRun.channel_energy_j`) never goes below 0.
        dt: the tick (s).

    After the run: ``shown`` [n, 3] (the restorer's output for the packet due at each tick,
    before saturation and gating), ``felt`` [n, 3], ``vel_remote`` [n, 3] (the velocity of the
    position the far side acted on), ``lost_backward`` and ``lost_forward`` [n] (the packet due
    at each tick was lost), ``damped_op`` / ``damped_r`` [n] (a controller acted),
    ``recv_r_in_log`` / ``recv_op_in_log`` [n] (the other side's input energy as each side knew
    it).
    """

    def __init__(self, n: int, d_back: int, d_fwd: int, fmax: float, lost_back, lost_fwd,
                 restorer, passivity: str = "none", dt: float = 1e-3):
        if d_back < 1 or d_fwd < 0:
            raise ValueError(f"delays must be >= 1 (backward) and >= 0 samples, got "
                             f"{d_back}, {d_fwd}")
        if passivity not in PASSIVITY:
            raise ValueError(f"unknown passivity control {passivity!r} (known: "
                             f"{', '.join(PASSIVITY)})")
        self.n, self.db, self.df, self.fmax = n, int(d_back), int(d_fwd), float(fmax)
        self.lost_b = np.asarray(lost_back, bool)
        self.lost_f = np.asarray(lost_fwd, bool)
        self.restorer = restorer
        self.tdpa, self.dt = passivity == "tdpa", float(dt)
        self.shown = np.zeros((n, 3))
        self.felt_log = np.zeros((n, 3))
        self.vel_remote = np.zeros((n, 3))
        self.lost_backward = np.zeros(n, bool)
        self.lost_forward = np.zeros(n, bool)
        self._last = 0                    # the last command received (its tick)
        self._op = np.zeros(6, np.float32)
        # TDPA (docs/loop.md): each port's cumulative input and output energy; what each side
        # sends in its packets (its input energy) and the last value it received of the other's
        self.e_op_in = self.e_op_out = self.e_r_in = self.e_r_out = 0.0
        self.op_in_sent = np.zeros(n)     # carried by forward packet i
        self.r_in_sent = np.zeros(n)      # carried by backward packet i
        self.recv_r_in = self.recv_op_in = 0.0
        self.recv_r_in_log = np.zeros(n)  # the remote's input energy as the operator knew it
        self.recv_op_in_log = np.zeros(n)
        self.damped_op = np.zeros(n, bool)    # the operator side's controller acted
        self.damped_r = np.zeros(n, bool)     # the remote side's controller acted
        self._q = np.zeros(3)             # the position the far side acted on last tick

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
            if not lost:
                self.recv_r_in = self.r_in_sent[j]
            if enabled:
                out = saturate(shown, self.fmax)
        if self.tdpa:
            out = self._operator_port(i, np.array(out), vel[i - 1] if i else np.zeros(3))
        self.felt_log[i] = out
        return out

    def _operator_port(self, i, f, v):
        """The operator side's controller: a variable damper on the displayed force so that
        the energy given to the hand never exceeds what the remote has reported taking in
        (f . v is the power the device gives the hand; v: the velocity measured at the start
        of the tick)."""
        p = float(f @ v)
        allowed = max(0.0, (self.recv_r_in - self.e_op_out) / self.dt)
        if p > allowed and v @ v > 0:
            f = f - (p - allowed) / float(v @ v) * v   # alpha >= 0 along v
            norm = float(np.linalg.norm(f))
            if norm > self.fmax:                       # scaling down keeps f . v <= allowed
                f = f * (self.fmax / norm)
            p = float(f @ v)
            self.damped_op[i] = True
        self.e_op_out += max(p, 0.0) * self.dt
        self.e_op_in += max(-p, 0.0) * self.dt
        self.op_in_sent[i] = self.e_op_in
        self.recv_r_in_log[i] = self.recv_r_in
        return tuple(float(x) for x in f)

    def command(self, i, pos, vel, force):
        j = i - self.df
        if j >= 0:
            if self.lost_f[j]:
                self.lost_forward[i] = True
            else:
                self._last = j
                self.recv_op_in = self.op_in_sent[j]
        q, v = pos[self._last], vel[self._last]
        if i == 0:
            self._q = np.array(q, float)
        if self.tdpa:
            q, v = self._remote_port(i, q, force[i - 1] if i else np.zeros(3))
        # the velocity of the position the far side acts on (what moves the environment)
        self.vel_remote[i] = (np.asarray(q, float) - self._q) / self.dt
        self._q = np.array(q, float)
        return q, v

    def _remote_port(self, i, q_cmd, f):
        """The remote side's controller: the far side moves toward the commanded position, its
        velocity damped along the measured force ``f`` (start of the tick) so that the energy
        given to the environment (-f . v) never exceeds what the operator has reported putting
        in. What the damper held back is made up later, when the budget allows (the position
        drift compensation)."""
        vt = (np.asarray(q_cmd, float) - self._q) / self.dt
        p = float(-(f @ vt))
        allowed = max(0.0, (self.recv_op_in - self.e_r_out) / self.dt)
        if p > allowed and f @ f > 0:
            vt = vt + (p - allowed) / float(f @ f) * f   # beta >= 0 along f
            p = float(-(f @ vt))
            self.damped_r[i] = True
        self.e_r_out += max(p, 0.0) * self.dt
        self.e_r_in += max(-p, 0.0) * self.dt
        self.r_in_sent[i] = self.e_r_in
        self.recv_op_in_log[i] = self.recv_op_in
        return self._q + vt * self.dt, vt


PASSIVITY = ("none", "tdpa")
