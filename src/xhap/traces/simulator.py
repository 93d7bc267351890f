"""Physics-based teleoperation simulator at 1 kHz (the built-in default data).

Signal chain per sample (one-way delay d on both channels)::

    human intention --arm impedance--> operator device (Phantom Omni-like: tip mass, damping,
        position quantisation, filtered differentiator)  --position/velocity, delay d-->
    teleoperator (mass under PD position control) <--contact--> environment
        (rigid surface: stiff spring-damper + Coulomb friction; movable box: mass with
         stick-slip ground friction)  --force sensor (noise, bias drift, tap transients)-->
    force packet --delay d--> operator device renders it (saturated at 3.3 N) --> human feels it

Recorded per sample: time, device position and velocity (what the operator side has locally)
and the teleoperator's measured force (what the packets carry).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, sosfilt

from ..config import rng_for
from .behaviour import Human, Sense
from .params import SimParams, sample_params
from .schema import ACTIVITIES, FREE, OBJECT, SURFACE, Trace

G = 9.81
VEPS = 1e-3       # m/s: below this tangential speed the contact sticks again


def _tremor(rng, n, p: SimParams) -> np.ndarray:
    """[n, 3] physiological tremor: band-passed noise around tremor_hz with the given RMS."""
    lo, hi = max(1.0, p.tremor_hz - 2.0), p.tremor_hz + 2.0
    sos = butter(2, [lo, hi], btype="bandpass", fs=p.rate_hz, output="sos")
    w = sosfilt(sos, rng.standard_normal((n, 3)), axis=0)
    return w * (p.tremor_rms_m / max(w.std(), 1e-12))


class _Device:
    """The operator's device: the human arm (impedance to the intended position plus tremor)
    drives the tip mass against the device damping and the rendered force; the encoder
    quantises the position and a first-order filter differentiates it."""

    def __init__(self, p: SimParams, start):
        self.p = p
        self.xo = list(start)
        self.vo = [0.0, 0.0, 0.0]
        self.xh_prev = list(start)
        self.q_prev = [round(v / p.device_resolution_m) * p.device_resolution_m for v in start]
        self.vf = [0.0, 0.0, 0.0]
        self.m = p.arm_mass_kg + p.device_tip_mass_kg
        self.alpha = 1.0 - math.exp(-2 * math.pi * p.velocity_cutoff_hz * p.dt)

    def step(self, intended, tremor_i, grip: float, felt, pos_i, vel_i) -> None:
        """One 1 ms sample; writes the recorded position and velocity into pos_i, vel_i."""
        p, dt, res = self.p, self.p.dt, self.p.device_resolution_m
        xo, vo, vf, q_prev = self.xo, self.vo, self.vf, self.q_prev
        k_arm = p.arm_stiffness_nm * grip
        b_arm = p.arm_damping_nsm * grip
        xh = [intended[j] + tremor_i[j] for j in range(3)]
        for j in range(3):
            vh = (xh[j] - self.xh_prev[j]) / dt
            a = (k_arm * (xh[j] - xo[j]) + b_arm * (vh - vo[j]) - p.device_damping_nsm * vo[j]
                 + felt[j]) / self.m
            vo[j] += a * dt
            xo[j] += vo[j] * dt
            q = round(xo[j] / res) * res
            vf[j] += self.alpha * ((q - q_prev[j]) / dt - vf[j])
            q_prev[j] = q
            pos_i[j] = q
            vel_i[j] = vf[j]
        self.xh_prev = xh


class _Remote:
    """The teleoperator and its environment: a mass under PD position control tracking the
    delayed operator command, in contact with a rigid surface (stiff spring-damper, stick-slip
    Coulomb friction through a tangential spring) and, in the dynamic activities, a movable box
    (an x-z box with stick-slip ground friction)."""

    def __init__(self, p: SimParams, start, has_box: bool):
        self.p, self.has_box = p, has_box
        self.h = p.dt / p.substeps
        self.xr = [start[0] + 0.01, start[1] - 0.01, start[2] + 0.005]
        self.vr = [0.0, 0.0, 0.0]
        self.xb, self.vb = -p.object_width_m / 2, 0.0
        kt_tool = p.tool_stiffness_nm
        # the contact stiffness is the object's in series with the tool tip's
        self.ks = p.surface_stiffness_nm * kt_tool / (p.surface_stiffness_nm + kt_tool)
        self.kb = p.object_stiffness_nm * kt_tool / (p.object_stiffness_nm + kt_tool)
        self.mu_s, self.mu_d = p.surface_mu, p.surface_mu * p.kinetic_ratio
        # Hunt-Crossley contact damping F = k p (1 + 1.5 alpha v): no force jump at first touch
        self.hc = 1.5 * p.contact_alpha_sm
        self.k_tan, self.b_tan = self.ks, 2 * 0.5 * math.sqrt(self.ks * p.robot_mass_kg)
        self.anchor = None                            # stick point of the tangential spring
        self.sticking = True
        self.top = p.surface_z_m + p.object_height_m
        self.xb_lo, self.xb_hi = -0.075, 0.075 - p.object_width_m
        self.kp, self.kd, self.mr = p.robot_kp_nm, p.robot_kd_nsm, p.robot_mass_kg

    def step(self, qc, vc, enabled: bool):
        """One sample (``substeps`` integrations); returns the contact force (ex, ey, ez) on
        the tool and the contact flag of the last substep."""
        ex = ey = ez = 0.0
        cflag = FREE
        for _ in range(self.p.substeps):
            ex, ey, ez, cflag = self._substep(qc, vc, enabled)
        return ex, ey, ez, cflag

    def _substep(self, qc, vc, enabled: bool):
        p = self.p
        xr, vr = self.xr, self.vr
        ex = ey = ez = 0.0
        fbox = 0.0
        load = p.object_mass_kg * G
        cflag = FREE
        pen = p.surface_z_m - xr[2]
        if pen > 0.0:
            ex, ey, ez = self._surface(pen)
            cflag = SURFACE
        else:
            self.anchor = None
        if self.has_box and self.xb < xr[0] < self.xb + p.object_width_m and xr[2] < self.top:
            cflag = OBJECT
            ex, ey, ez, fbox, load = self._box_contact(ex, ey, ez, fbox, load)
        if self.has_box:
            self._box_ground(fbox, load)
        kp, kd, mr, h = self.kp, self.kd, self.mr, self.h
        for j, ej in ((0, ex), (1, ey), (2, ez)):
            u = kp * (qc[j] - xr[j]) + kd * (vc[j] - vr[j]) if enabled else -kd * vr[j]
            vr[j] += (u + ej) / mr * h
            xr[j] += vr[j] * h
        return ex, ey, ez, cflag

    def _surface(self, pen: float):
        """Rigid surface (normal +z) with stick-slip: a tangential spring to the stick point,
        capped by the friction cone (mu_s while stuck, mu_d while slipping)."""
        xr, vr, k_tan, b_tan = self.xr, self.vr, self.k_tan, self.b_tan
        fn = self.ks * pen * (1.0 - self.hc * vr[2])
        if not fn > 0.0:
            self.anchor = None
            return 0.0, 0.0, 0.0
        if self.anchor is None:
            self.anchor = [xr[0], xr[1]]
            self.sticking = True
        anchor = self.anchor
        tx = -k_tan * (xr[0] - anchor[0]) - b_tan * vr[0]
        ty = -k_tan * (xr[1] - anchor[1]) - b_tan * vr[1]
        mag = math.sqrt(tx * tx + ty * ty)
        lim = (self.mu_s if self.sticking else self.mu_d) * fn
        if mag > lim:
            sc = lim / mag
            tx, ty = tx * sc, ty * sc
            anchor[0] = xr[0] + (tx + b_tan * vr[0]) / k_tan
            anchor[1] = xr[1] + (ty + b_tan * vr[1]) / k_tan
            self.sticking = False
        elif math.sqrt(vr[0] * vr[0] + vr[1] * vr[1]) < VEPS:
            self.sticking = True
        return 0.0 + tx, 0.0 + ty, 0.0 + fn

    def _box_contact(self, ex, ey, ez, fbox, load):
        """The movable box (x-z AABB): top face (normal +z) or a side face (normal -+x), with
        tool-object friction; returns the updated tool force, force on the box and its load."""
        p, xr, vr, xb, vb = self.p, self.xr, self.vr, self.xb, self.vb
        kb, hc, mut = self.kb, self.hc, p.tool_object_mu
        pl, pr, pt = xr[0] - xb, xb + p.object_width_m - xr[0], self.top - xr[2]
        if pt < pl and pt < pr:                          # on top (normal +z)
            fn = kb * pt * (1.0 - hc * vr[2])
            if fn > 0.0:
                rvx = vr[0] - vb
                c = mut * fn / math.sqrt(rvx * rvx + vr[1] * vr[1] + VEPS * VEPS)
                ex -= c * rvx
                ey -= c * vr[1]
                ez += fn
                fbox += c * rvx
                load += fn
        else:                                            # side faces (normal -+x)
            side = -1.0 if pl <= pr else 1.0
            pen_b = pl if side < 0 else pr
            fn = kb * pen_b * (1.0 - hc * side * (vr[0] - vb))
            if fn > 0.0:
                c = mut * fn / math.sqrt(vr[1] * vr[1] + vr[2] * vr[2] + VEPS * VEPS)
                ex += side * fn
                ey -= c * vr[1]
                ez -= c * vr[2]
                fbox -= side * fn
        return ex, ey, ez, fbox, load

    def _box_ground(self, fbox: float, load: float) -> None:
        """The box on the ground: stick-slip Coulomb friction, walls at the workspace edge."""
        p, vb, h = self.p, self.vb, self.h
        mb, mus, mud = p.object_mass_kg, p.object_mu_s, p.object_mu_d
        if vb == 0.0:
            if abs(fbox) > mus * load:
                ab = (fbox - math.copysign(mud * load, fbox)) / mb
            else:
                ab = 0.0
        else:
            ab = (fbox - math.copysign(mud * load, vb)) / mb
        vnew = vb + ab * h
        if vb != 0.0 and vnew * vb < 0.0:
            vnew = 0.0
        self.vb = vnew
        self.xb += vnew * h
        if self.xb < self.xb_lo or self.xb > self.xb_hi:
            self.xb = min(max(self.xb, self.xb_lo), self.xb_hi)
            self.vb = 0.0


class _Sensor:
    """The force sensor: contact force + tap transient at contact onset + Brownian bias drift +
    white noise + a tare offset that settles after activation (and a step after shutdown)."""

    def __init__(self, p: SimParams, rng, n: int):
        self.p = p
        self.noise = rng.standard_normal((n, 3)) * p.sensor_noise_n
        # bias: Brownian drift whose std after one hour is bias_drift_per_hour * full scale
        sig = p.bias_drift_per_hour * p.sensor_full_scale_n / math.sqrt(3600.0)
        self.bias = np.cumsum(rng.standard_normal((n, 3)) * sig * math.sqrt(p.dt), axis=0)
        tare_dir = rng.standard_normal(3)
        self.tare = tare_dir / np.linalg.norm(tare_dir) * p.tare_offset_n
        self.vib_a, self.vib_t0, self.vib_axis, self.vib_sign = 0.0, -1.0, 2, 1.0
        self.was_contact = False
        self.tap_w = 2 * math.pi * p.tap_freq_hz

    def read(self, i: int, t: float, contact, remote: _Remote, t_on: float, t_off: float,
             off_step, force_i) -> int:
        """Write the measured force of sample i into force_i; return the contact flag."""
        p = self.p
        ex, ey, ez, cflag = contact
        vr = remote.vr
        in_contact = cflag != FREE and (ex != 0.0 or ey != 0.0 or ez != 0.0)
        if in_contact and not self.was_contact:
            if cflag == SURFACE or (cflag == OBJECT and abs(ez) > abs(ex)):
                self.vib_axis, self.vib_sign, vn = 2, 1.0, -vr[2]
            else:
                self.vib_axis = 0
                self.vib_sign = 1.0 if ex > 0 else -1.0
                vn = abs(vr[0] - remote.vb)
            self.vib_a, self.vib_t0 = p.tap_gain_ns * max(vn, 0.0), t
        self.was_contact = in_contact
        e = [ex, ey, ez]
        if in_contact and t - self.vib_t0 < 8 * p.tap_decay_s:
            tau = t - self.vib_t0
            e[self.vib_axis] += (self.vib_sign * self.vib_a * math.exp(-tau / p.tap_decay_s)
                                 * math.sin(self.tap_w * tau))
        off = self.tare * math.exp(-max(0.0, t - t_on) / p.tare_tau_s)
        for j in range(3):
            f = e[j] + self.bias[i, j] + self.noise[i, j] + off[j]
            if t >= t_off:
                f += off_step[j]
            force_i[j] = f
        return cflag if in_contact else FREE


def _felt(force: np.ndarray, i: int, d: int, enabled: bool, fmax: float):
    """What the operator feels at sample i: the teleoperator's force d samples ago, saturated
    at the device's peak force (zero while the motors are off)."""
    if not (enabled and i >= d):
        return 0.0, 0.0, 0.0
    fx, fy, fz = force[i - d]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > fmax:
        sc = fmax / norm
        fx, fy, fz = fx * sc, fy * sc, fz * sc
    return fx, fy, fz


def run_loop(p: SimParams, human: Human, sense: Sense, device: _Device, tremor, t_on: float,
             t_off: float, d: int, box_x, environment, channel=None):
    """The 1 kHz loop both worlds share. Per sample: the operator feels the force of d samples
    ago (saturated), the human's plan advances, the device moves and is measured, and
    ``environment(i, t, q, v, enabled, force_i)`` answers the command of d samples ago by
    writing the recorded force into ``force_i`` and returning the contact flag; ``box_x()``
    is where the human sees the box. Returns (pos, vel, force [n, 3], contact [n]).

    ``channel`` (:mod:`xhap.loop`) replaces the perfect link between the two sides: per sample
    ``channel.felt(i, force, pos, vel, enabled)`` gives what the operator feels and
    ``channel.command(i, pos, vel, force)`` the (position, velocity) the far side acts on."""
    n, dt = p.n, p.dt
    plan = human.run()
    pos, vel, force = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    contact = np.zeros(n, dtype=np.int8)
    seen_box = getattr(channel, "box", None)      # a channel may log where the box was seen
    for i in range(n):
        t = i * dt
        enabled = t_on <= t < t_off
        felt = _felt(force, i, d, enabled, p.device_max_force_n) if channel is None else \
            channel.felt(i, force, pos, vel, enabled)
        sense.t, sense.fx, sense.fy, sense.fz, sense.box_x = t, *felt, box_x()
        if seen_box is not None:
            seen_box[i] = sense.box_x
        next(plan)
        device.step(human.pos, tremor[i], human.grip, felt, pos[i], vel[i])
        if channel is None:
            k = i - d if i >= d else 0      # the far side acts on the command d samples ago
            q, v = pos[k], vel[k]
        else:
            q, v = channel.command(i, pos, vel, force)
        contact[i] = environment(i, t, q, v, enabled, force[i])
    return pos, vel, force, contact


def simulate(activity: str, repetition: int = 0, seed: int = 2025,
             params: SimParams | None = None, channel=None) -> Trace:
    """Simulate one session. The same (activity, repetition, seed, params) gives the same trace.

    If ``params`` is None, per-session values are drawn from ``params.RANGES``. ``channel``:
    a factory ``(params, d) -> channel`` of the link between the two sides (:func:`run_loop`;
    None: the perfect link of d samples each way).
    """
    if activity not in ACTIVITIES:
        raise ValueError(f"unknown activity {activity!r} (known: {', '.join(ACTIVITIES)})")
    rng = rng_for(seed, "trace", activity, repetition)
    p = params if params is not None else sample_params(rng)
    n, dt = p.n, p.dt
    d = int(p.delay_ms * p.rate_hz / 1000.0)
    # the draws in this order: tremor, sensor, phases, then the human's plan
    tremor = _tremor(rng, n, p)
    sensor = _Sensor(p, rng, n)
    t_on = p.start_s * rng.uniform(0.1, 0.2)               # motors and rendering enabled
    t_off = p.duration_s - rng.uniform(1.0, 2.5)             # motors disabled
    off_step = rng.standard_normal(3) * 0.1                  # sensor offset after shutdown

    sense = Sense()
    human = Human(p, rng, sense, activity)
    device = _Device(p, human.pos)
    remote = _Remote(p, human.pos, activity.startswith("dyn_"))

    def environment(i, t, q, v, enabled, force_i):
        c = remote.step(q, v, enabled)
        return sensor.read(i, t, c, remote, t_on, t_off, off_step, force_i)

    pos, vel, force, contact = run_loop(p, human, sense, device, tremor, t_on, t_off, d,
                                        lambda: remote.xb, environment,
                                        None if channel is None else channel(p, d))

    meta = {"activity": activity, "repetition": int(repetition), "seed": int(seed),
            "source": "xhap-simulator", "rate_hz": p.rate_hz, "params": p.to_dict(),
            "t_on_s": t_on, "t_off_s": t_off, "units": {"t": "s", "pos": "m", "vel": "m/s",
                                                         "force": "N"}}
    return Trace(np.arange(n) * dt, pos, vel, force, meta, contact)
