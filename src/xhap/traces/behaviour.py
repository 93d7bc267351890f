"""The simulated human: reaching movements, pauses, force regulation and reactions.

Each activity is a generator that advances one sample per ``next()`` and moves the human's
*intended* hand position ``Human.pos``; the arm impedance in :mod:`.simulator` turns the
intention into device motion. The human reads what a person has at hand through ``Sense``:
the force felt through the device (delayed, saturated), and where the movable object is
(vision). Reaching is minimum-jerk (Flash & Hogan 1985); the force regulation is a slow
integral loop (a person adjusts pressing depth at ~1-2 Hz); taps end on a felt-force reaction
after a short reflex delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import SimParams


def min_jerk(s: float) -> float:
    """The minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 of progress s in [0, 1] (Flash and
    Hogan 1985): zero velocity and acceleration at both ends."""
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass
class Sense:
    t: float = 0.0
    fx: float = 0.0   # felt force (N), operator side, after delay and device saturation
    fy: float = 0.0
    fz: float = 0.0
    box_x: float = 0.0  # left face of the movable object (m)


class Human:
    """Intention generator for one session. ``grip`` scales the arm impedance."""

    def __init__(self, p: SimParams, rng: np.random.Generator, sense: Sense, activity: str):
        self.p, self.rng, self.s, self.activity = p, rng, sense, activity
        self.dt = p.dt
        self.home = [0.0, -0.045, 0.02]
        self.pos = list(self.home)
        self.grip = 1.0
        self.zs = p.surface_z_m
        self.top = p.surface_z_m + p.object_height_m
        # the stiffness the human's force regulation expects (the follower's, or the rendered)
        self.k_contact = p.robot_kp_nm
        self.k_side = p.robot_kp_nm         # the same along x (a movable object's faces)
        self.backoff_m = 0.002              # pressing depth given up per sample near saturation
        # tapping: the height range above the surface a tap starts from, and the stand-off from
        # an object's face (m); the virtual world taps from higher, i.e. faster
        self.tap_lift = (0.003, 0.006)
        self.tap_standoff = 0.004
        self.tap_dwell = (0.008, 0.02)      # s from the peak force to the reflex lift
        self.tap_hold = None                # (lo, hi) s resting at the bottom of a tap, or None

    # ---------------------------------------------------------------- primitives
    def k_along(self, axis: int) -> float:
        """The contact stiffness the human expects along ``axis``: the floor's (z) or an
        object face's (x)."""
        return self.k_contact if axis == 2 else self.k_side

    def move(self, target, T: float | None = None, grip: float = 1.0):
        p0 = list(self.pos)
        d = math.dist(p0, target)
        if T is None:
            T = min(1.2, max(0.25, d / self.p.reach_speed_mps))
        n = max(1, int(round(T / self.dt)))
        self.grip = grip
        for k in range(1, n + 1):
            s = k / n
            b = min_jerk(s)
            self.pos = [p0[i] + (target[i] - p0[i]) * b for i in range(3)]
            yield

    def pause(self, T: float, grip: float = 1.0):
        self.grip = grip
        for _ in range(max(1, int(round(T / self.dt)))):
            yield

    def press(self, f_target: float, T: float, slide=None, axis: int = 2, sign: float = 1.0,
              wander: float = 0.15):
        """Regulate the felt force along ``axis`` (normal ``sign``) to ``f_target`` for T s,
        optionally sliding the other coordinates to ``slide`` (minimum-jerk)."""
        p = self.p
        n = max(1, int(round(T / self.dt)))
        # the felt force grows with the command's penetration through the follower's stiffness
        k_eff = self.k_along(axis)
        gain = 2 * math.pi * p.regulation_hz / k_eff
        vmax = 0.015 * self.dt          # guarded approach: at most 15 mm/s of pressing depth
        ramp = self.rng.uniform(0.2, 0.5)
        wf = self.rng.uniform(0.15, 0.5)
        ph = self.rng.uniform(0, 2 * math.pi)
        base = list(self.pos)
        depth_ref = self.pos[axis]
        depth = 0.0
        self.grip = p.grip_gain
        for k in range(n):
            tau = k * self.dt
            f_des = f_target * min(1.0, tau / ramp) * (1 + wander * math.sin(2 * math.pi * wf * tau
                                                                              + ph))
            felt = sign * (self.s.fx, self.s.fy, self.s.fz)[axis]
            if felt > 0.95 * p.device_max_force_n:       # reflex: back off near saturation
                depth -= self.backoff_m
            depth += min(vmax, max(-vmax, self.dt * gain * (f_des - felt)))
            depth = min(max(depth, -0.01), 0.03)
            pos = list(self.pos)
            pos[axis] = depth_ref - sign * depth
            if slide is not None:
                s = (k + 1) / n
                b = min_jerk(s)
                for i in range(3):
                    if i != axis:
                        pos[i] = base[i] + (slide[i] - base[i]) * b
            self.pos = pos
            yield

    def strike_down(self, axis: int, sign: float, target: float, f_peak: float, T: float):
        """A minimum-jerk move of ``axis`` toward ``target`` over T s that ends a reflex delay
        (``tap_dwell``) after the felt force along the normal ``sign`` reaches ``f_peak``."""
        start = self.pos[axis]
        n = max(1, int(round(T / self.dt)))
        reflex = int(round(self.rng.uniform(*self.tap_dwell) / self.dt))
        hit = None
        for k in range(1, n + 1):
            self.pos[axis] = start + (target - start) * min_jerk(k / n)
            felt = sign * (self.s.fx, self.s.fy, self.s.fz)[axis]
            if hit is None and felt >= f_peak:
                hit = k
            if hit is not None and k - hit >= reflex:
                break
            yield

    def tap(self, axis: int, sign: float, contact_coord: float, f_peak: float, period: float):
        """One tap toward a face at ``contact_coord`` (normal ``sign`` along ``axis``)."""
        p = self.p
        start = list(self.pos)
        depth = 0.0005 + f_peak / self.k_along(axis)
        t_down = period * self.rng.uniform(0.4, 0.55)
        self.grip = p.grip_gain
        yield from self.strike_down(axis, sign, contact_coord - sign * depth, f_peak, t_down)
        if self.tap_hold is not None:
            yield from self.pause(self.rng.uniform(*self.tap_hold), grip=p.grip_gain)
        up = list(self.pos)
        up[axis] = start[axis]
        yield from self.move(up, T=period * self.rng.uniform(0.25, 0.35), grip=p.grip_gain)

    # ---------------------------------------------------------------- session
    def run(self):
        p, rng = self.p, self.rng
        yield from self.pause(p.start_s * rng.uniform(0.15, 0.3))       # devices powering up
        yield from self.move([0.0, 0.0, self.zs + 0.02], T=rng.uniform(2.0, 3.5))
        while self.s.t < p.start_s:
            yield from self.pause(0.05)
        body = getattr(self, "_" + self.activity)
        while self.s.t < p.stop_s:
            yield from body()
        yield from self.move([self.pos[0], self.pos[1], self.zs + 0.03], T=0.8)
        yield from self.move(self.home, T=rng.uniform(2.0, 3.0))
        while True:
            yield

    def _spot(self):
        return [self.rng.uniform(-0.05, 0.05), self.rng.uniform(-0.035, 0.035)]

    def _above_surface(self, h=None):
        x, y = self._spot()
        h = self.rng.uniform(0.008, 0.02) if h is None else h
        return [x, y, self.zs + h]

    def _rb_push_hold(self):
        rng = self.rng
        yield from self.move(self._above_surface())
        yield from self.move([self.pos[0], self.pos[1], self.zs + 0.002], T=rng.uniform(0.4, 0.8))
        f = self.p.hold_force_n * rng.uniform(0.7, 1.3)
        yield from self.press(f, rng.uniform(2.5, 7.0), wander=rng.uniform(0.05, 0.2))
        yield from self.move([self.pos[0], self.pos[1], self.zs + 0.015], T=rng.uniform(0.3, 0.6))
        yield from self.pause(rng.uniform(0.3, 1.5))

    def _rb_tap(self):
        rng = self.rng
        yield from self.move(self._above_surface(rng.uniform(*self.tap_lift)))
        for _ in range(int(rng.integers(4, 11))):
            period = 1.0 / (self.p.tap_rate_hz * rng.uniform(0.85, 1.15))
            yield from self.tap(2, 1.0, self.zs, self.p.tap_peak_n * rng.uniform(0.7, 1.2),
                                period)
            if rng.random() < 0.5:
                nxt = list(self.pos)
                nxt[0] += rng.uniform(-0.004, 0.004)
                nxt[1] += rng.uniform(-0.004, 0.004)
                yield from self.move(nxt, T=0.08)
        yield from self.pause(rng.uniform(0.4, 1.5))

    def stroke(self):
        """RB Inter.'s stroke: slide to a new spot under a varying pressing force."""
        rng = self.rng
        f = self.p.hold_force_n * rng.uniform(0.4, 1.2)
        x, y = self._spot()
        dist = math.hypot(x - self.pos[0], y - self.pos[1])
        T = max(0.4, dist / rng.uniform(0.02, 0.1))
        yield from self.press(f, T, slide=[x, y, 0.0], wander=rng.uniform(0.1, 0.3))

    def _rb_inter(self):
        rng = self.rng
        yield from self.move(self._above_surface())
        yield from self.move([self.pos[0], self.pos[1], self.zs + 0.002], T=rng.uniform(0.3, 0.6))
        for _ in range(int(rng.integers(2, 6))):
            yield from self.stroke()
            if rng.random() < 0.3:   # brief release and re-contact while exploring
                yield from self.move([self.pos[0], self.pos[1], self.zs + 0.006], T=0.25)
                yield from self.move([self.pos[0], self.pos[1], self.zs + 0.001], T=0.3)
        yield from self.move([self.pos[0], self.pos[1], self.zs + 0.015], T=rng.uniform(0.3, 0.6))
        yield from self.pause(rng.uniform(0.2, 1.0))

    # movable object: pushed or tapped along x from either side
    def _object_side(self):
        cx = self.s.box_x + self.p.object_width_m / 2
        if cx > 0.035:
            return -1.0          # near the right edge: push it back (from its right side)
        if cx < -0.035:
            return 1.0
        return 1.0 if self.rng.random() < 0.5 else -1.0

    def _go_to_face(self, direction: float):
        """Move beside the object's face, passing over the object if it is in the way."""
        rng = self.rng
        w = self.p.object_width_m
        face = self.s.box_x if direction > 0 else self.s.box_x + w
        y = rng.uniform(-0.03, 0.03)
        z = self.zs + rng.uniform(0.005, 0.012)
        stand = face - direction * rng.uniform(0.01, 0.02)
        wrong_side = (self.pos[0] - face) * direction > 0
        if wrong_side or self.pos[2] < self.top + 0.005:
            yield from self.move([self.pos[0], self.pos[1], self.top + 0.015], T=0.4)
        yield from self.move([stand, y, self.top + 0.015])
        yield from self.move([stand, y, z], T=rng.uniform(0.3, 0.5))
        return face

    def _dyn_push(self):
        rng = self.rng
        d = self._object_side()
        face = yield from self._go_to_face(d)
        yield from self.move([face + d * 0.002, self.pos[1], self.pos[2]], T=rng.uniform(0.4, 0.8))
        dist = rng.uniform(0.015, 0.04)
        lead = rng.uniform(0.003, 0.008)
        yield from self.move([self.pos[0] + d * (dist + lead), self.pos[1], self.pos[2]],
                             T=dist / rng.uniform(0.02, 0.06), grip=self.p.grip_gain)
        yield from self.pause(rng.uniform(0.2, 0.8), grip=self.p.grip_gain)
        yield from self.move([self.pos[0] - d * 0.02, self.pos[1], self.pos[2]], T=0.4)
        yield from self.pause(rng.uniform(0.2, 1.0))

    def _dyn_tap(self):
        rng = self.rng
        d = self._object_side()
        face = yield from self._go_to_face(d)
        yield from self.move([face - d * self.tap_standoff, self.pos[1], self.pos[2]], T=0.4)
        for _ in range(int(rng.integers(4, 9))):
            face = self.s.box_x if d > 0 else self.s.box_x + self.p.object_width_m
            stand = face - d * self.tap_standoff
            if abs(self.pos[0] - stand) > 0.002:  # follow the object as it slides
                yield from self.move([stand, self.pos[1], self.pos[2]], T=0.25)
            period = 1.0 / (self.p.tap_rate_hz * rng.uniform(0.85, 1.15))
            yield from self.tap(0, -d, face, self.p.tap_peak_n * rng.uniform(0.6, 1.1), period)
        yield from self.move([self.pos[0] - d * 0.01, self.pos[1], self.pos[2]], T=0.3)
        yield from self.pause(rng.uniform(0.3, 1.2))
