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


def _tremor(rng, n, p: SimParams) -> np.ndarray:
    """[n, 3] physiological tremor: band-passed noise around tremor_hz with the given RMS."""
    lo, hi = max(1.0, p.tremor_hz - 2.0), p.tremor_hz + 2.0
    sos = butter(2, [lo, hi], btype="bandpass", fs=p.rate_hz, output="sos")
    w = sosfilt(sos, rng.standard_normal((n, 3)), axis=0)
    return w * (p.tremor_rms_m / max(w.std(), 1e-12))


def simulate(activity: str, repetition: int = 0, seed: int = 2025,
             params: SimParams | None = None) -> Trace:
    """Simulate one session. The same (activity, repetition, seed, params) gives the same trace.

    If ``params`` is None, per-session values are drawn from ``params.RANGES``.
    """
    if activity not in ACTIVITIES:
        raise ValueError(f"unknown activity {activity!r} (known: {', '.join(ACTIVITIES)})")
    rng = rng_for(seed, "trace", activity, repetition)
    p = params if params is not None else sample_params(rng)
    n, dt = p.n, p.dt
    h = dt / p.substeps
    d = int(p.delay_ms * p.rate_hz / 1000.0)

    tremor = _tremor(rng, n, p)
    noise = rng.standard_normal((n, 3)) * p.sensor_noise_n
    # bias: Brownian drift whose std after one hour is bias_drift_per_hour * full scale
    sig = p.bias_drift_per_hour * p.sensor_full_scale_n / math.sqrt(3600.0)
    bias = np.cumsum(rng.standard_normal((n, 3)) * sig * math.sqrt(dt), axis=0)
    tare_dir = rng.standard_normal(3)
    tare = tare_dir / np.linalg.norm(tare_dir) * p.tare_offset_n
    t_on = p.start_s * rng.uniform(0.1, 0.2)               # motors and rendering enabled
    t_off = p.duration_s - rng.uniform(1.0, 2.5)             # motors disabled
    off_step = rng.standard_normal(3) * 0.1                  # sensor offset after shutdown

    sense = Sense()
    human = Human(p, rng, sense, activity)
    plan = human.run()
    has_box = activity.startswith("dyn_")

    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    force = np.zeros((n, 3))
    contact = np.zeros(n, dtype=np.int8)

    # state
    xo = list(human.pos)
    vo = [0.0, 0.0, 0.0]
    xh_prev = list(human.pos)
    q_prev = [round(v / p.device_resolution_m) * p.device_resolution_m for v in xo]
    vf = [0.0, 0.0, 0.0]
    xr = [xo[0] + 0.01, xo[1] - 0.01, xo[2] + 0.005]
    vr = [0.0, 0.0, 0.0]
    xb, vb = -p.object_width_m / 2, 0.0
    vib_a, vib_t0, vib_axis, vib_sign = 0.0, -1.0, 2, 1.0
    was_contact = False

    m_dev = p.arm_mass_kg + p.device_tip_mass_kg
    res = p.device_resolution_m
    alpha = 1.0 - math.exp(-2 * math.pi * p.velocity_cutoff_hz * dt)
    kp, kd, mr = p.robot_kp_nm, p.robot_kd_nsm, p.robot_mass_kg
    kt_tool = p.tool_stiffness_nm
    # the contact stiffness is the object's in series with the tool tip's
    ks = p.surface_stiffness_nm * kt_tool / (p.surface_stiffness_nm + kt_tool)
    mu_s, mu_d = p.surface_mu, p.surface_mu * p.kinetic_ratio
    # Hunt-Crossley contact damping F = k p (1 + 1.5 alpha v): no force jump at first touch
    hc = 1.5 * p.contact_alpha_sm
    k_tan, b_tan = ks, 2 * 0.5 * math.sqrt(ks * mr)
    anchor = None                                 # stick point of the tangential spring
    sticking = True
    kb = p.object_stiffness_nm * kt_tool / (p.object_stiffness_nm + kt_tool)
    mb, mus, mud = p.object_mass_kg, p.object_mu_s, p.object_mu_d
    mut = p.tool_object_mu
    zs, top, wb = p.surface_z_m, p.surface_z_m + p.object_height_m, p.object_width_m
    veps = 1e-3
    fmax = p.device_max_force_n
    xb_lo, xb_hi = -0.075, 0.075 - wb
    tap_w = 2 * math.pi * p.tap_freq_hz
    sqrt = math.sqrt

    for i in range(n):
        t = i * dt
        enabled = t_on <= t < t_off
        # ---- operator side: felt force = teleoperator force d samples ago, saturated
        if enabled and i >= d:
            fx, fy, fz = force[i - d]
            norm = sqrt(fx * fx + fy * fy + fz * fz)
            if norm > fmax:
                sc = fmax / norm
                fx, fy, fz = fx * sc, fy * sc, fz * sc
        else:
            fx = fy = fz = 0.0
        sense.t, sense.fx, sense.fy, sense.fz, sense.box_x = t, fx, fy, fz, xb
        next(plan)
        g = human.grip
        k_arm = p.arm_stiffness_nm * g
        b_arm = p.arm_damping_nsm * g
        xh = [human.pos[j] + tremor[i, j] for j in range(3)]
        frender = (fx, fy, fz)
        for j in range(3):
            vh = (xh[j] - xh_prev[j]) / dt
            a = (k_arm * (xh[j] - xo[j]) + b_arm * (vh - vo[j]) - p.device_damping_nsm * vo[j]
                 + frender[j]) / m_dev
            vo[j] += a * dt
            xo[j] += vo[j] * dt
            q = round(xo[j] / res) * res
            vf[j] += alpha * ((q - q_prev[j]) / dt - vf[j])
            q_prev[j] = q
            pos[i, j] = q
            vel[i, j] = vf[j]
        xh_prev = xh

        # ---- teleoperator side: tracks the operator command of d samples ago
        k = i - d if i >= d else 0
        qc, vc = pos[k], vel[k]
        ex = ey = ez = 0.0
        cflag = FREE
        for _ in range(p.substeps):
            ex = ey = ez = 0.0
            fbox = 0.0
            load = mb * G
            cflag = FREE
            pen = zs - xr[2]
            if pen > 0.0:                                   # rigid surface (normal +z)
                fn = ks * pen * (1.0 - hc * vr[2])
                if fn > 0.0:
                    # stick-slip: a tangential spring to the stick point, capped by the
                    # friction cone (mu_s while stuck, mu_d while slipping)
                    if anchor is None:
                        anchor = [xr[0], xr[1]]
                        sticking = True
                    tx = -k_tan * (xr[0] - anchor[0]) - b_tan * vr[0]
                    ty = -k_tan * (xr[1] - anchor[1]) - b_tan * vr[1]
                    mag = sqrt(tx * tx + ty * ty)
                    lim = (mu_s if sticking else mu_d) * fn
                    if mag > lim:
                        sc = lim / mag
                        tx, ty = tx * sc, ty * sc
                        anchor[0] = xr[0] + (tx + b_tan * vr[0]) / k_tan
                        anchor[1] = xr[1] + (ty + b_tan * vr[1]) / k_tan
                        sticking = False
                    elif sqrt(vr[0] * vr[0] + vr[1] * vr[1]) < veps:
                        sticking = True
                    ex += tx
                    ey += ty
                    ez += fn
                else:
                    anchor = None
                cflag = SURFACE
            else:
                anchor = None
            if has_box and xb < xr[0] < xb + wb and xr[2] < top:   # movable box (x-z AABB)
                pl, pr, pt = xr[0] - xb, xb + wb - xr[0], top - xr[2]
                cflag = OBJECT
                if pt < pl and pt < pr:                          # on top (normal +z)
                    fn = kb * pt * (1.0 - hc * vr[2])
                    if fn > 0.0:
                        rvx = vr[0] - vb
                        c = mut * fn / sqrt(rvx * rvx + vr[1] * vr[1] + veps * veps)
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
                        c = mut * fn / sqrt(vr[1] * vr[1] + vr[2] * vr[2] + veps * veps)
                        ex += side * fn
                        ey -= c * vr[1]
                        ez -= c * vr[2]
                        fbox -= side * fn
            # box on the ground: stick-slip Coulomb friction
            if has_box:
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
                vb = vnew
                xb += vb * h
                if xb < xb_lo or xb > xb_hi:
                    xb = min(max(xb, xb_lo), xb_hi)
                    vb = 0.0
            for j, ej in ((0, ex), (1, ey), (2, ez)):
                u = kp * (qc[j] - xr[j]) + kd * (vc[j] - vr[j]) if enabled else -kd * vr[j]
                vr[j] += (u + ej) / mr * h
                xr[j] += vr[j] * h

        # ---- force sensor: contact force + tap transient + bias + noise
        in_contact = cflag != FREE and (ex != 0.0 or ey != 0.0 or ez != 0.0)
        if in_contact and not was_contact:
            if cflag == SURFACE or (cflag == OBJECT and abs(ez) > abs(ex)):
                vib_axis, vib_sign, vn = 2, 1.0, -vr[2]
            else:
                vib_axis = 0
                vib_sign = 1.0 if ex > 0 else -1.0
                vn = abs(vr[0] - vb)
            vib_a, vib_t0 = p.tap_gain_ns * max(vn, 0.0), t
        was_contact = in_contact
        e = [ex, ey, ez]
        if in_contact and t - vib_t0 < 8 * p.tap_decay_s:
            tau = t - vib_t0
            e[vib_axis] += vib_sign * vib_a * math.exp(-tau / p.tap_decay_s) * math.sin(tap_w * tau)
        off = tare * math.exp(-max(0.0, t - t_on) / p.tare_tau_s)
        for j in range(3):
            f = e[j] + bias[i, j] + noise[i, j] + off[j]
            if t >= t_off:
                f += off_step[j]
            force[i, j] = f
        contact[i] = cflag if in_contact else FREE

    t_arr = np.arange(n) * dt
    meta = {"activity": activity, "repetition": int(repetition), "seed": int(seed),
            "source": "xhap-simulator", "rate_hz": p.rate_hz, "params": p.to_dict(),
            "t_on_s": t_on, "t_off_s": t_off, "units": {"t": "s", "pos": "m", "vel": "m/s",
                                                         "force": "N"}}
    return Trace(t_arr, pos, vel, force, meta, contact)
