"""The virtual-environment world: forces *rendered* by a haptic loop from the device position,
the regime of the paper's Phantom Omni recordings (docs/data.md, "Two worlds").

Signal chain per 1 ms sample (one-way delay d on both directions)::

    human intention --arm impedance--> operator device (tip mass, damping, encoder quantisation,
        filtered differentiator)  --position/velocity, d samples late-->
    rendering server: god-object proxy (Zilles & Salisbury 1995) on a rigid floor and a movable
        box; F = k (proxy - device) - b (v . n) n, friction through the proxy (static mu_s
        while the tangential spring force stays inside the cone, mu_d when it slides), the box a
        rigid body with ground stick-slip, the force saturated at the device's peak
        --rendered force, d samples late--> the device renders it --> the human feels it

No force sensor: the recorded force is the rendered one, exactly zero in free space and before
activation / after shutdown; in ``light-contact`` the encoder's 0.055 mm steps feed straight into
it (k x 0.055 mm = 0.04 N at 700 N/m), ``stiff-contact`` low-passes the received positions first.
Every parameter's source or reason: docs/data.md, "Fact sheet: every simulator parameter".
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..config import rng_for
from .behaviour import Human, Sense
from .params import SimParams, sample_params
from .schema import ACTIVITIES, FREE, OBJECT, SURFACE, Trace
from .simulator import G, _Device, _tremor, run_loop
from .sustained import SustainedHuman

VIRTUAL_VERSION = 4        # bump when the rendering changes: the cache key includes it


@dataclass(frozen=True)
class DeviceProfile:
    """An impedance-type haptic device as CHAI3D describes it [S] (docs/data.md, "Fact sheet")."""

    name: str
    max_force_n: float
    max_stiffness_nm: float       # the stable rendering stiffness
    max_damping_nsm: float
    resolution_m: float
    # the manufacturer's per-axis stiffness in our frame (x lateral, y depth, z up); None: the
    # stable maximum on every axis
    datasheet_stiffness_nm: tuple | None = None


PROFILES = {
    # [S] CPhantomDevices.cpp; per-axis stiffness: the Omni specification (X > 1.26, Y > 2.31,
    # Z > 1.02 N/mm in the device frame, Y up and Z toward the user: our x, z, y)
    "omni": DeviceProfile("omni", 3.3, 700.0, 5.0, 5.5e-5, (1260.0, 1020.0, 2310.0)),
    "falcon": DeviceProfile("falcon", 8.0, 3000.0, 20.0, 6e-5),  # [S] CDeltaDevices.cpp;
}                                                                 # resolution [GK]


@dataclass(frozen=True)
class RenderParams:
    stiffness_fraction: float = 1.0    # k = this x the device's stable maximum [S]
    damping_fraction: float = 0.2      # [GK]; b = this x the device's maximum damping [D]
    surface_mu_s: float = 0.5          # [S] TUM scene's object friction (mu_s = mu_d = 0.5)
    surface_mu_d: float = 0.4          # a little below static, for true sticking [GK]
    box_face_mu_s: float = 0.5
    box_face_mu_d: float = 0.4
    # taps on a virtual surface start higher: impact speeds of 50-200 mm/s [GK] (docs/data.md,
    # "Fact sheet": onset slopes 0.035-0.14 N per sample at 700 N/m [D])
    tap_lift_m: tuple = (0.008, 0.02)
    tap_standoff_m: float = 0.012      # [GK]
    tap_dwell_s: tuple = (0.008, 0.02)  # after the peak force, as in the robot world [GK]
    tap_hold_s: tuple = (0.1, 0.25)     # a stylus tap rests on the surface briefly [GK]
    # "stable": k = stiffness_fraction x the device's stable maximum on every axis (CHAI3D);
    # "datasheet": the device's per-axis specification (DeviceProfile.datasheet_stiffness_nm)
    stiffness: str = "stable"
    # the server's second-order low-pass of the received device position (Hz; 0: none) [D]
    position_filter_hz: float = 0.0
    # the human's activity plans: "light" (brief contacts) or "sustained" (contact for most
    # of the session, as the activity names say); see .sustained
    behaviour: str = "light"
    # the hand's grip in contact (the arm impedance's gain, SimParams.grip_gain; None: that
    # value): a stylus held on a stiff wall is gripped harder (impedance rises with grip [S]
    # van Beek 2015, qualitative; x2.5 [GK])
    grip_gain: float | None = None
    # a viscous field over the whole workspace, F = -b v (N s/m; 0: none), the haptic effect
    # CHAI3D calls cEffectViscosity: free space is no longer exactly 0 N (used for the
    # user-data benchmark, a world unlike the built-in ones)
    viscous_nsm: float = 0.0


# The virtual world's profiles (``data.profile``; docs/data.md, "Profiles").
SCENE_PROFILES = {
    # CHAI3D's stable 700 N/m with a fifth of the maximum damping, raw encoder positions,
    # brief contacts: one-step prediction is easy (a hold restores ~99.9 % at 0.05 N)
    "light-contact": RenderParams(),
    # the paper's regime (Sec. IV-C): the device's specified per-axis stiffness rendered as a
    # pure spring over a 2 + 2 ms loop, so a held stylus rings near the contact resonance
    # (~10 Hz, in the tremor band) just inside the passivity limit; the server smooths the
    # positions it receives (the paper's force jerk rules out raw encoder steps, which at
    # 2.31 N/mm are 0.13 N each); contact for most of every session
    "stiff-contact": RenderParams(damping_fraction=0.0, stiffness="datasheet",
                                  position_filter_hz=60.0, behaviour="sustained",
                                  tap_lift_m=(0.004, 0.01), grip_gain=2.5),
}
DEFAULT_PROFILE = "stiff-contact"


def render_params(profile: str) -> RenderParams:
    if profile not in SCENE_PROFILES:
        raise ValueError(f"unknown virtual-world profile {profile!r} "
                         f"(known: {', '.join(SCENE_PROFILES)})")
    return SCENE_PROFILES[profile]


def stiffness_of(prof: DeviceProfile, r: RenderParams) -> tuple[float, float, float]:
    """Rendering stiffness per axis (N/m)."""
    if r.stiffness == "datasheet" and prof.datasheet_stiffness_nm is not None:
        return tuple(float(k) for k in prof.datasheet_stiffness_nm)
    k = prof.max_stiffness_nm * r.stiffness_fraction
    return (k, k, k)


class _Lowpass2:
    """Second-order Butterworth low-pass per axis (direct form II transposed), starting at
    rest at ``start``: what the rendering server does to the device positions it receives."""

    def __init__(self, cutoff_hz: float, rate_hz: float, start):
        from scipy.signal import butter

        b, a = butter(2, cutoff_hz, fs=rate_hz)
        self.b, self.a = [float(x) for x in b], [float(x) for x in a]
        # steady state for a constant input x: z1 = (b1 + b2 - a1 - a2) x, z2 = (b2 - a2) x
        self.z1 = [(self.b[1] + self.b[2] - self.a[1] - self.a[2]) * x for x in start]
        self.z2 = [(self.b[2] - self.a[2]) * x for x in start]

    def __call__(self, x):
        b0, b1, b2 = self.b
        _, a1, a2 = self.a
        y = []
        for j in range(3):
            yj = b0 * x[j] + self.z1[j]
            self.z1[j] = b1 * x[j] - a1 * yj + self.z2[j]
            self.z2[j] = b2 * x[j] - a2 * yj
            y.append(yj)
        return y


class _Proxy:
    """God-object proxy over a floor (z < zs) and a movable box (x in (xb, xb + w), z < top, all
    y). The proxy never enters an obstacle; it sticks on the contact surface while the
    tangential spring force k |proxy_t - device_t| stays below mu_s Fn, else slides so that it
    equals mu_d Fn."""

    def __init__(self, p: SimParams, r: RenderParams, k: float, start, has_box: bool):
        self.p, self.r, self.k = p, r, k
        self.pos = list(start)
        self.face = None                  # active constraint: "floor", "top", "left", "right"
        self.stuck = True
        self.has_box = has_box
        self.zs, self.top, self.w = p.surface_z_m, p.surface_z_m + p.object_height_m, \
            p.object_width_m

    def _inside(self, q, xb) -> str | None:
        if self.has_box and xb < q[0] < xb + self.w and q[2] < self.top:
            return "box"
        return "floor" if q[2] < self.zs else None

    def _entry(self, q, xb) -> str:
        """The face the segment proxy -> q crosses first."""
        p = self.pos
        best, face = math.inf, "floor"
        d = [q[j] - p[j] for j in range(3)]
        cand = [("floor", self.zs, 2, -1.0)]
        if self.has_box:
            cand += [("top", self.top, 2, -1.0), ("left", xb, 0, 1.0),
                     ("right", xb + self.w, 0, -1.0)]
        for name, c, ax, direction in cand:
            if d[ax] * direction <= 0:
                continue
            t = (c - p[ax]) / d[ax]
            if not -1e-9 <= t <= 1.0 + 1e-9:
                continue
            hit = [p[j] + t * d[j] for j in range(3)]
            if name == "floor" and self.has_box and xb < hit[0] < xb + self.w:
                continue                  # under the box: it is reached through the box
            if name in ("left", "right") and not hit[2] < self.top:
                continue
            if name == "top" and not xb <= hit[0] <= xb + self.w:
                continue
            if t < best:
                best, face = t, name
        return face

    def mu_s(self) -> float:
        side = self.face in ("left", "right")
        return self.r.box_face_mu_s if side else self.r.surface_mu_s

    def normal(self):
        return {"floor": (2, 1.0), "top": (2, 1.0), "left": (0, -1.0), "right": (0, 1.0)}[
            self.face]

    def plane(self, xb) -> float:
        return {"floor": self.zs, "top": self.top, "left": xb, "right": xb + self.w}[self.face]

    def update(self, q, xb) -> None:
        """Move the proxy toward the device position q (the box's left face at xb)."""
        inside = self._inside(q, xb)
        if inside is None:
            self.pos, self.face, self.stuck = list(q), None, True
            return
        if self.face is None or (inside == "floor") != (self.face == "floor"):
            self.face = self._entry(q, xb)
            self.stuck = True
            ax, sign = self.normal()
            start = list(self.pos)
            start[ax] = self.plane(xb)
            self.pos = start
        ax, sign = self.normal()
        c = self.plane(xb)
        pen = (c - q[ax]) * sign                   # penetration depth along the normal
        if pen <= 0.0:                             # left through the contact face's plane
            self.pos, self.face, self.stuck = list(q), None, True
            return
        fn = self.k[ax] * pen
        on_box_side = self.face in ("left", "right")
        mu_s = self.r.box_face_mu_s if on_box_side else self.r.surface_mu_s
        mu_d = self.r.box_face_mu_d if on_box_side else self.r.surface_mu_d
        tang = [j for j in range(3) if j != ax]
        prox = list(self.pos)
        prox[ax] = c
        dt = [q[j] - prox[j] for j in tang]
        # the tangential spring force (per-axis stiffness)
        ft = math.hypot(*(self.k[j] * dj for j, dj in zip(tang, dt)))
        if ft > (mu_s if self.stuck else mu_d) * fn:
            keep = mu_d * fn / ft                   # slide: stay on the dynamic cone's edge
            for j, dj in zip(tang, dt):
                prox[j] = q[j] - dj * keep
            self.stuck = False
        else:
            self.stuck = ft <= mu_d * fn
        self.pos = prox


class _Scene:
    """The rendering server: the proxy, the box (rigid body, ground stick-slip) and the force."""

    def __init__(self, p: SimParams, r: RenderParams, prof: DeviceProfile, start, has_box):
        self.p = p
        self.k = stiffness_of(prof, r)
        self.b = prof.max_damping_nsm * r.damping_fraction
        self.viscous = r.viscous_nsm
        self.lowpass = _Lowpass2(r.position_filter_hz, p.rate_hz, start) \
            if r.position_filter_hz > 0 else None
        self.fmax = prof.max_force_n
        self.proxy = _Proxy(p, r, self.k, start, has_box)
        self.has_box = has_box
        self.xb, self.vb = -p.object_width_m / 2, 0.0
        self.xb_lo, self.xb_hi = -0.075, 0.075 - p.object_width_m

    def render(self, q, v, enabled: bool):
        """(force [3] on the device, contact flag) for device position q and velocity v."""
        if self.lowpass is not None:
            q = self.lowpass(q)
        if not enabled:
            self.proxy.update(q, self.xb)     # the scene runs; the motors are off
            return (0.0, 0.0, 0.0), FREE
        pr = self.proxy
        pr.update(q, self.xb)
        if pr.face is None:
            self._box(0.0, 0.0)
            if self.viscous:
                return self._saturate([-self.viscous * x for x in v]), FREE
            return (0.0, 0.0, 0.0), FREE
        f = [self.k[j] * (pr.pos[j] - q[j]) for j in range(3)]
        ax, sign = pr.normal()
        vn = v[ax] * sign if pr.face in ("floor", "top") else (v[ax] - self.vb) * sign
        fn = max(f[ax] * sign - self.b * vn, 0.0)    # damping along the normal, never pulling
        f[ax] = sign * fn
        # friction through the proxy, within the cone of the normal force actually rendered
        tang = [j for j in range(3) if j != ax]
        ft = math.hypot(*(f[j] for j in tang))
        mu = pr.mu_s()
        if ft > mu * fn:
            for j in tang:
                f[j] *= mu * fn / ft
        on_box = pr.face in ("left", "right", "top")
        if self.viscous:
            # the box feels the contact force (saturated as the device would), not the field
            c = self._saturate(f)
            self._box(-c[0] if on_box else 0.0, c[2] if pr.face == "top" else 0.0)
            f = self._saturate([fj - self.viscous * vj for fj, vj in zip(f, v)])
            return f, OBJECT if on_box else SURFACE
        f = self._saturate(f)
        # the reaction on the box: horizontal push on a side face, the load on its top
        self._box(-f[0] if on_box else 0.0, f[2] if pr.face == "top" else 0.0)
        return f, OBJECT if on_box else SURFACE

    def _saturate(self, f):
        """The force scaled down to the device's peak (direction kept)."""
        norm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        if norm > self.fmax:
            sc = self.fmax / norm
            return tuple(x * sc for x in f)
        return tuple(f)

    def _box(self, push: float, extra_load: float) -> None:
        """The box on the ground (1 kHz): stick-slip Coulomb friction, walls at the edge; the
        proxy on a side face moves with it."""
        if not self.has_box:
            return
        p, h = self.p, 1.0 / self.p.rate_hz
        mb = p.object_mass_kg
        load = mb * G + max(extra_load, 0.0)
        vb = self.vb
        if vb == 0.0:
            ab = (push - math.copysign(p.object_mu_d * load, push)) / mb \
                if abs(push) > p.object_mu_s * load else 0.0
        else:
            ab = (push - math.copysign(p.object_mu_d * load, vb)) / mb
        vnew = vb + ab * h
        if vb != 0.0 and vnew * vb < 0.0:
            vnew = 0.0
        x_old = self.xb
        self.vb = vnew
        self.xb = min(max(self.xb + vnew * h, self.xb_lo), self.xb_hi)
        if self.xb in (self.xb_lo, self.xb_hi):
            self.vb = 0.0
        if self.proxy.face in ("left", "right", "top"):
            self.proxy.pos[0] += self.xb - x_old


def simulate_virtual(activity: str, repetition: int = 0, seed: int = 2025,
                     params: SimParams | None = None, device: str = "omni",
                     profile: str = DEFAULT_PROFILE, render: RenderParams | None = None,
                     channel=None) -> Trace:
    """One session of the virtual world in ``profile`` (``SCENE_PROFILES``; ``render``
    overrides its rendering parameters); the same arguments give the same trace. ``channel``:
    the link between the two sides (:func:`~xhap.traces.simulator.simulate`)."""
    if activity not in ACTIVITIES:
        raise ValueError(f"unknown activity {activity!r} (known: {', '.join(ACTIVITIES)})")
    prof = PROFILES[device]
    rng = rng_for(seed, "virtual", activity, repetition)
    p = params if params is not None else sample_params(rng)
    p = dataclasses.replace(p, device_max_force_n=prof.max_force_n,
                            device_resolution_m=prof.resolution_m)
    n, dt = p.n, p.dt
    d = int(p.delay_ms * p.rate_hz / 1000.0)
    tremor = _tremor(rng, n, p)
    t_on = p.start_s * rng.uniform(0.1, 0.2)
    t_off = p.duration_s - rng.uniform(1.0, 2.5)
    sense = Sense()
    render = render if render is not None else render_params(profile)
    if render.grip_gain is not None:
        p = dataclasses.replace(p, grip_gain=render.grip_gain)
    human = (SustainedHuman if render.behaviour == "sustained" else Human)(p, rng, sense,
                                                                          activity)
    scene = _Scene(p, render, prof, human.pos, activity.startswith("dyn_"))
    # the human regulates against the rendered stiffness: the floor's (z) and the box faces' (x)
    human.k_contact, human.k_side = scene.k[2], scene.k[0]
    human.tap_lift, human.tap_standoff = render.tap_lift_m, render.tap_standoff_m
    human.tap_dwell, human.tap_hold = render.tap_dwell_s, render.tap_hold_s
    dev = _Device(p, human.pos)

    def environment(i, t, q, v, enabled, force_i):
        f, c = scene.render(q, v, enabled)      # the server renders the position d samples late
        force_i[:] = f
        return c

    pos, vel, force, contact = run_loop(p, human, sense, dev, tremor, t_on, t_off, d,
                                        lambda: scene.xb, environment,
                                        None if channel is None else channel(p, d))
    meta = {"activity": activity, "repetition": int(repetition), "seed": int(seed),
            "source": "xhap-simulator", "world": "virtual", "device": device,
            "rate_hz": p.rate_hz, "params": p.to_dict(), "render": dataclasses.asdict(render),
            "profile": profile if render == SCENE_PROFILES.get(profile) else "custom",
            "stiffness_nm": list(scene.k), "damping_nsm": scene.b, "t_on_s": t_on, "t_off_s": t_off,
            "units": {"t": "s", "pos": "m", "vel": "m/s", "force": "N"}}
    return Trace(np.arange(n) * dt, pos, vel, force, meta, contact)
