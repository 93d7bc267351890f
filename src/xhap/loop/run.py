"""One teleoperation session closed over the lossy link, beside the same loop over a perfect one.

    res = run_session(cfg, "dyn_push", repetition=3, estimator=load("ridge"), snr_db=12.0)
    res.metrics["transparency"]["rms_n"], res.metrics["lossless"]["energy"]["generated_j"]

The session is the built-in one (the world, device, profile and seed of ``cfg``; its own
simulator parameters), re-simulated with a :class:`~.channel.LinkChannel` in its loop: the human
feels the restored force and reacts to it, so the trajectory differs from the recorded one
wherever a restoration error matters. The lossless loop is the same session through a
:class:`~.channel.PerfectChannel` with the same delay (with the world's delay: the built-in
session itself, bit for bit).

Energy convention (docs/loop.md). Each port is sampled at the start of a tick, as its
controller measures it: the operator device's velocity ``vel_port[i] = vel[i-1]``, the far side's
force ``force_port[i] = force[i-1]``. Power flows into the channel at the operator port when the
hand moves against the force it feels, ``-felt[i] . vel_port[i]``, and out at the remote port
when the far side moves against the environment's force, ``-force_port[i] . vel_remote[i]``
(``vel_remote``: the velocity of the position the far side acted on; the force arrays are the
forces the environment and the device apply, in one sign convention). The channel's energy is
what it has taken in minus what it has given out,

    E(t) = sum over ticks <= t of (force_port . vel_remote - felt . vel_port) * dt,

a passive channel keeps E(t) >= 0, and what it generated is -min(0, min_t E(t)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..codec.stream import heartbeat_samples
from ..errors import ConfigError
from ..estimators.classical import ZeroOrderHold
from ..estimators.loading import load_for, weights_path
from ..realtime.backends import on_backend
from ..traces.dataset import _one
from .backward import DeadbandBackward, Plausible, PredictiveBackward
from .channel import LinkChannel, PerfectChannel
from .control import COMMANDS, PASSIVITY


@dataclass
class LoopRun:
    """Per tick [n] or [n, 3]: the operator device's ``pos``, ``vel``, the force it applied to
    the hand (``felt``), the far side's force (``force``), the velocity it acted on
    (``vel_remote``), the contact flag, the lost flags of each direction, and the channel's
    energy (``channel_energy_j``)."""

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    felt: np.ndarray
    force: np.ndarray
    vel_remote: np.ndarray
    contact: np.ndarray
    lost_backward: np.ndarray
    lost_forward: np.ndarray
    delay: int                   # one-way delay of the backward channel (samples)
    meta: dict = field(default_factory=dict)
    box: np.ndarray | None = None            # [n] where the human saw the box (m)
    sent_backward: np.ndarray | None = None  # [n] a force packet left at each tick
    channel: object = field(default=None, repr=False)   # the channel, with its logs

    @staticmethod
    def _start(a: np.ndarray) -> np.ndarray:
        """``a`` as sampled at the start of each tick (the value after the tick before)."""
        out = np.zeros_like(a)
        out[1:] = a[:-1]
        return out

    @property
    def vel_port(self) -> np.ndarray:
        return self._start(self.vel)

    @property
    def force_port(self) -> np.ndarray:
        return self._start(self.force)

    @property
    def channel_energy_j(self) -> np.ndarray:
        dt = float(self.t[1] - self.t[0])
        p = (self.force_port * self.vel_remote).sum(1) - (self.felt * self.vel_port).sum(1)
        return np.cumsum(p) * dt

    def arrays(self) -> dict:
        """The npz of ``xhap loop run --out``: every per-tick array as sampled at the start of
        its tick (so that ``channel_energy_j`` is the cumulative sum of
        (force_rendered . vel_remote - force_felt . vel) dt over them)."""
        return {"t": self.t, "pos": self._start(self.pos), "vel": self.vel_port,
                "force_felt": self.felt, "force_rendered": self.force_port,
                "vel_remote": self.vel_remote,
                "contact": self.contact, "lost_backward": self.lost_backward.astype(np.int8),
                "lost_forward": self.lost_forward.astype(np.int8),
                "channel_energy_j": self.channel_energy_j}


def _simulate(cfg, activity: str, repetition: int, factory):
    d = cfg.data
    return _one((activity, repetition, cfg.seed, d.duration_s, d.world, d.device, d.profile),
                channel=factory)


def _mask(n: int, loss, seed: int, stream: str, snr_db) -> np.ndarray:
    m = np.zeros(n, bool)
    if loss is not None:
        m[loss.lost_steps(n, seed, stream, snr_db)] = True
    return m


def run_loop(cfg, activity: str, repetition: int, estimator, window: int, loss=None,
             snr_db: float | None = None, delay_ms: float | None = None,
             lossless: bool = False, passivity: str | None = None,
             command: str | None = None, codec: str | None = None,
             ack: bool | None = None, predictor=None) -> LoopRun:
    """One session in the loop. ``loss``: a loss model (:func:`xhap.link.loss.loss_model`;
    None: nothing lost), its draws for the backward and the forward packets from their own
    streams of ``cfg.seed``; ``delay_ms``: the one-way delay of each direction (None:
    ``loop.delay_ms``, whose 0 is the world's, drawn per session); ``passivity``, ``command``:
    registered components (:mod:`.control`; None: ``loop.passivity``, ``loop.command``);
    ``codec``: the backward stream, ``none``, ``deadband`` or ``predictive`` (:mod:`.backward`;
    None: ``loop.codec``), ``ack`` its acknowledgment, ``predictor`` predictive coding's
    predictor (None: ``codec.predictor``, loaded; its window is the loop's); ``lossless``: the
    perfect channel instead (with a controller or a codec: a link that loses nothing, under the
    same control and coding: the loop a run is compared with)."""
    lc = cfg.loop
    passivity = lc.passivity if passivity is None else passivity
    command = lc.command if command is None else command
    codec = lc.codec if codec is None else codec
    ack = lc.ack if ack is None else ack
    if delay_ms is None and lc.delay_ms > 0:
        delay_ms = lc.delay_ms
    PASSIVITY.get(passivity), COMMANDS.get(command)          # known, before any work
    if codec not in CODECS:
        raise ConfigError("loop.codec", f"must be one of {', '.join(CODECS)}, got {codec!r}")
    if codec == "predictive" and predictor is None:
        predictor, _ = load_receiver(cfg.codec.predictor, None, cfg.data.world, "auto",
                                     cfg.restoration.handover, cfg.restoration.handover_blend)
    if predictor is not None and getattr(predictor, "window", None) not in (None, window):
        raise ConfigError("codec.predictor", f"its window is {predictor.window}, the "
                                             f"loop's receiver's {window}: use one window")
    made: dict = {}

    def factory(p, d_world):
        d = d_world if delay_ms is None else max(1, int(round(delay_ms * p.rate_hz / 1000.0)))
        made["d"], made["fmax"] = d, p.device_max_force_n
        if lossless and passivity == "none" and codec == "none":
            made["ch"] = ch = _Logged(PerfectChannel(d, p.device_max_force_n), p.n, p.dt)
            return ch
        tag = f"{activity}:{repetition}"
        lb = _mask(p.n, None if lossless else loss, cfg.seed, f"loop-backward:{tag}", snr_db)
        lf = _mask(p.n, None if lossless else loss, cfg.seed, f"loop-forward:{tag}", snr_db)
        est = estimator or ZeroOrderHold()
        back = None
        if codec != "none":
            c = cfg.codec
            args = (lb, est, window, c.k, c.a_n, heartbeat_samples(c.heartbeat_ms, p.rate_hz),
                    ack, d, d, lf)
            if codec == "deadband":
                back = DeadbandBackward(*args)
            else:                      # both sides predict through the same plausibility
                bound = cfg.data.max_force_n
                args = (lb, Plausible(est, bound), *args[2:])
                back = PredictiveBackward(*args, Plausible(predictor, bound))
        made["ch"] = ch = LinkChannel(p.n, d, d, p.device_max_force_n, lb, lf, est, window,
                                      passivity, p.dt, command, back, lc.horizon_ms)
        return ch

    tr = _simulate(cfg, activity, repetition, factory)
    ch = made["ch"]
    sent = getattr(getattr(ch, "back", None), "sent", None)
    return LoopRun(tr.t, tr.pos, tr.vel, ch.felt_log, tr.force, ch.vel_remote, tr.contact,
                   ch.lost_backward, ch.lost_forward, made["d"],
                   {"activity": activity, "repetition": repetition, "world": cfg.data.world,
                    "delay_samples": made["d"], "device_max_force_n": made["fmax"],
                    "t_on_s": tr.meta["t_on_s"], "t_off_s": tr.meta["t_off_s"],
                    "codec": codec, "ack": bool(ack),
                    "passivity": passivity, "command": command},
                   box=ch.box, sent_backward=sent, channel=ch)


CODECS = ("none", "deadband", "predictive")


def load_receiver(name: str, weights_dir=None, world: str | None = None,
                  backend: str = "auto", handover: str = "auto", blend: int = 0):
    """(the receiver ``name`` with its weights and hand-over, on ``backend``, the warnings):
    ``auto`` runs xhap on the native C kernel where a compiler is
    (:mod:`xhap.realtime.backends`)."""
    est, notes = load_for(name, weights_dir, None, world, handover, blend)
    return on_backend(est, name, backend, weights_path(name, weights_dir)[0], world), notes


class _Logged:
    """A perfect channel that keeps what :class:`LinkChannel` keeps (felt, vel_remote)."""

    def __init__(self, inner: PerfectChannel, n: int, dt: float):
        self.inner, self.dt, self._q = inner, dt, None
        self.felt_log = np.zeros((n, 3))
        self.vel_remote = np.zeros((n, 3))
        self.lost_backward = np.zeros(n, bool)
        self.lost_forward = np.zeros(n, bool)
        self.box = np.full(n, np.nan)

    def felt(self, i, force, pos, vel, enabled):
        out = self.inner.felt(i, force, pos, vel, enabled)
        self.felt_log[i] = out
        return out

    def command(self, i, pos, vel, force):
        q, v = self.inner.command(i, pos, vel, force)
        self.vel_remote[i] = 0.0 if self._q is None else (q - self._q) / self.dt
        self._q = np.array(q, float)
        return q, v
