"""The registered per-port components of the loop: passivity controllers and command policies.

A passivity controller (``loop.passivity``; :data:`PASSIVITY`) sits at both ports of the
channel. Per tick the channel hands it the force about to be displayed and the device's
measured velocity (:meth:`operator`), and the position the far side is about to act on with the
force it measured (:meth:`remote`); it hears of every packet that arrives (the energy figures
ride in them: :meth:`got_backward`, :meth:`got_forward`).

A command policy (``loop.command``; :data:`COMMANDS`) says what the far side acts on while the
command packets are lost: ``hold`` (the documented default: the last command received, as it
was sent) or ``extrapolate`` (dead reckoning from the last command's velocity, for at most
``horizon_ms``, then hold).

A plugin registers its own with ``@PASSIVITY.register("name")`` or
``@COMMANDS.register("name")`` and is then named by the config key like these.
"""

from __future__ import annotations

import numpy as np

from ..registry import Registry

PASSIVITY: Registry = Registry("passivity controller", "loop.passivity")
COMMANDS: Registry = Registry("command policy", "loop.command")


@PASSIVITY.register("none")
class NoControl:
    """No passivity control: the channel shows and acts on what it received."""

    def __init__(self, n: int, dt: float, fmax: float):
        self.n, self.dt, self.fmax = n, dt, fmax

    def operator(self, i: int, f: np.ndarray, v: np.ndarray) -> np.ndarray:
        return f

    def remote(self, i: int, q_cmd, v_cmd, q_prev: np.ndarray, f: np.ndarray):
        """(position, velocity) the far side acts on, from the command's."""
        return q_cmd, v_cmd

    def got_backward(self, j: int) -> None:
        pass

    def got_forward(self, j: int) -> None:
        pass


@PASSIVITY.register("tdpa")
class Tdpa(NoControl):
    """The time-domain passivity approach of the position-force architecture (Ryu, Kwon &
    Hannaford, IEEE T-RA 20(2) 2004; Artigas et al., IROS 2007).

    Each port observes its cumulative input and output energy; each side sends its input
    energy in its packets (``op_in_sent[i]`` rides in forward packet i, ``r_in_sent[i]`` in
    backward packet i), and a side that misses a packet keeps the last value it received (a
    loss makes it more conservative, never less). The operator side damps the displayed force
    along the measured velocity so that the energy given to the hand never exceeds the
    remote's reported input; the remote side damps its velocity along the measured force so
    that the energy given to the environment never exceeds the operator's reported input (its
    position follows the damped velocity and catches up with the command when the budget
    allows). Together the channel's energy never goes below 0.

    Logs [n]: ``damped_op`` / ``damped_r`` (a controller acted), ``recv_r_in_log`` /
    ``recv_op_in_log`` (the other side's input energy as each side knew it)."""

    def __init__(self, n: int, dt: float, fmax: float):
        super().__init__(n, dt, fmax)
        self.e_op_in = self.e_op_out = self.e_r_in = self.e_r_out = 0.0
        self.op_in_sent = np.zeros(n)
        self.r_in_sent = np.zeros(n)
        self.recv_r_in = self.recv_op_in = 0.0
        self.recv_r_in_log = np.zeros(n)
        self.recv_op_in_log = np.zeros(n)
        self.damped_op = np.zeros(n, bool)
        self.damped_r = np.zeros(n, bool)

    def got_backward(self, j: int) -> None:
        self.recv_r_in = self.r_in_sent[j]

    def got_forward(self, j: int) -> None:
        self.recv_op_in = self.op_in_sent[j]

    def operator(self, i, f, v):
        """A variable damper on the displayed force (f . v: the power the device gives the
        hand; v: the velocity measured at the start of the tick)."""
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
        return f

    def remote(self, i, q_cmd, v_cmd, q_prev, f):
        """The far side moves toward the commanded position, its velocity damped along the
        measured force ``f`` (start of the tick) so that the energy given to the environment
        (-f . v) never exceeds what the operator has reported putting in; what the damper
        held back is made up later, when the budget allows (the position drift
        compensation)."""
        vt = (np.asarray(q_cmd, float) - q_prev) / self.dt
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
        return q_prev + vt * self.dt, vt


@COMMANDS.register("hold")
class HoldCommand:
    """The far side acts on the last command it received, as it was sent."""

    def __init__(self, dt: float, horizon_ms: float = 0.0):
        self.dt = dt

    def __call__(self, due: int, last: int, pos, vel):
        """(position, velocity) to act on; ``due``: the tick of the command due now,
        ``last``: the tick of the last one received (``last < due`` after a loss)."""
        return pos[last], vel[last]


@COMMANDS.register("extrapolate")
class ExtrapolateCommand(HoldCommand):
    """Dead reckoning: the last command's position moved on at its velocity for the ticks it
    is overdue, for at most ``horizon_ms`` (then held there): the far side keeps moving the
    way the hand was moving instead of stopping at the first lost command."""

    def __init__(self, dt: float, horizon_ms: float = 20.0):
        super().__init__(dt)
        self.cap = max(0, int(round(horizon_ms * 1e-3 / dt)))

    def __call__(self, due, last, pos, vel):
        age = min(due - last, self.cap)
        if age <= 0:
            return pos[last], vel[last]
        return pos[last] + vel[last] * (age * self.dt), vel[last]
