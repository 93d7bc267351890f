"""The resource model of the capacity experiment (``capacity_model = "uma-drops"``): users
dropped in a UMa disc, the diversity copies each needs, admission into a band, the band's
ceiling, and the headline radius. Plain functions of arrays, shared by
:mod:`xhap.experiments.capacity` and its tests; docs/experiments.md describes the model.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import parse_mcs, rng_for
from ..coverage.budget import noise_floor_dbm
from ..coverage.uma import los_probability, pathloss_los, pathloss_nlos
from ..errors import XhapError
from .runtime import link_for


def res_per_copy(link) -> int:
    """Resource elements of one copy of one packet: ceil(N_b / eta)."""
    return math.ceil(link.packet_bits / link.spectral_efficiency)


def band_res(bandwidth_hz: float) -> float:
    """Resource elements the band holds per 1 ms: B x 1 ms."""
    return bandwidth_hz * 1e-3


def ceiling(users: int, bandwidth_hz: float, per_copy: int) -> int:
    """The most users any receiver can admit from ``users``: each costs at least one copy, so
    min(users, floor(B x 1 ms / per_copy))."""
    return min(int(users), int(band_res(bandwidth_hz) // per_copy))


def copies_needed(snrs: np.ndarray, req_db) -> np.ndarray:
    """[users] the fewest copies c whose requirement ``req_db[c-1]`` each SNR meets; 0 for a
    user no copy count serves (outage)."""
    ok = snrs[:, None] >= np.asarray(req_db, dtype=np.float64)[None, :]     # [users, copies]
    return np.where(ok.any(axis=1), ok.argmax(axis=1) + 1, 0)


def drop_draws(cfg, drop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The random numbers of one drop (seeded by the drop index), shared by every radius:
    [capacity_users] area quantiles, LOS uniforms and standard-normal shadowing quantiles."""
    rng = rng_for(cfg.seed, "capacity-drop", drop)
    n = cfg.experiments.capacity_users
    return rng.random(n), rng.random(n), rng.standard_normal(n)


def drop_snrs(cfg, drop: int, radius_m: float, draws=None) -> np.ndarray:
    """[capacity_users] mean SNR (dB) of the users of one drop in a disc of ``radius_m``
    (uniform over the annulus d_min .. radius_m by area); ``draws`` from :func:`drop_draws`
    (drawn here when not given).

    Every radius uses the same draws (common random numbers): a user keeps its area quantile,
    its LOS uniform and its shadowing quantile, so a larger disc moves it outwards (its LOS
    probability falls, its path loss rises) and its SNR does not rise, except where it turns
    NLOS with a shadowing quantile below -gap / (sigma_NLOS - sigma_LOS), gap the NLOS-LOS
    path-loss difference (at least 9.5 dB at 1.8 GHz from d_min = 10 m on: a quantile below
    -4.7, probability about 1e-6 per user).
    """
    cov = cfg.coverage
    r0, r1 = cov.d_min_m, float(radius_m)
    if r1 <= r0:
        raise XhapError(f"capacity radius {r1:g} m must exceed coverage.d_min_m ({r0:g} m)")
    u, v, z = drop_draws(cfg, drop) if draws is None else draws
    d = np.sqrt(r0 * r0 + u * (r1 * r1 - r0 * r0))           # area quantile u -> distance
    los = v < los_probability(d, cov.h_ut_m)
    pl = np.where(los, pathloss_los(d, cov.fc_ghz, cov.h_bs_m, cov.h_ut_m),
                  pathloss_nlos(d, cov.fc_ghz, cov.h_bs_m, cov.h_ut_m, cov.nlos_model))
    shadow = z * np.where(los, cov.sigma_los_db, cov.sigma_nlos_db)
    return (cov.ptx_dbm + cov.gtx_dbi + cov.grx_dbi - pl - shadow) - noise_floor_dbm(cov)


def admitted(snrs: np.ndarray, req_db, bandwidth_hz: float, per_copy: int) -> int:
    """The most users of one drop whose copies fit the band: each takes the fewest copies whose
    requirement its SNR meets (``req_db[c-1]`` for c copies), the cheapest admitted first."""
    copies = copies_needed(snrs, req_db)
    cost = np.sort(copies[copies > 0]) * per_copy
    return int(np.searchsorted(np.cumsum(cost), band_res(bandwidth_hz), side="right"))


def sweep(snrs, req_db, bandwidths_hz, per_copy: int) -> tuple[np.ndarray, np.ndarray]:
    """Admission over a grid. ``snrs[k][i]``: the users' SNRs of drop k at radius i. Returns
    (admitted [drops, radii, bandwidths] int, at_ceiling [same] bool: the drop reached
    :func:`ceiling`)."""
    counts = np.array([[[admitted(s, req_db, b, per_copy) for b in bandwidths_hz]
                        for s in per_radius] for per_radius in snrs], dtype=np.int64)
    users = np.array([[s.size for s in per_radius] for per_radius in snrs])
    cap = np.array([[[ceiling(n, b, per_copy) for b in bandwidths_hz] for n in row]
                    for row in users], dtype=np.int64)
    return counts, counts >= cap


def headline_radius(radii, flagged: dict) -> float | None:
    """The smallest radius at which no receiver is at the ceiling; ``flagged[name][i]`` says
    whether ``name`` is at the ceiling at ``radii[i]``. None where every radius has one."""
    free = [r for i, r in enumerate(radii) if not any(f[i] for f in flagged.values())]
    return min(free) if free else None


def interval95(x: np.ndarray) -> float:
    """Half-width of the 95 % Student-t interval of the mean of ``x`` (0 for one value)."""
    from scipy.stats import t

    if x.size < 2:
        return 0.0
    return float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))


def headline_bandwidths(cfg) -> tuple[tuple[float, ...], float]:
    """(the bandwidth sweep in MHz, sorted, with the channel's bandwidth
    ``coverage.bandwidth_hz`` in it; that bandwidth, the headline's)."""
    w = cfg.coverage.bandwidth_hz / 1e6
    return tuple(sorted({float(b) for b in cfg.experiments.capacity_bandwidths_mhz} | {w})), w


def from_min_snr(rt, done: dict | None, names) -> dict:
    """{(name, L_div, seed): s} already measured by the min-SNR experiment: its search at the
    configured link (MCS, code rate, L_div copies), ``restoration.capacity`` and paper mode is the
    very search :func:`requirement` would run (same steps, tolerance and seeds), so it is
    reused, not repeated. Empty when that experiment did not run or measured another link."""
    ms = (done or {}).get("min_snr")
    cfg, E = rt.cfg, rt.cfg.experiments
    R = rt.cfg.restoration
    if ms is None:
        return {}
    item = next((m for m in E.min_snr_mcs if link_for(cfg, *parse_mcs(m)) == cfg.link), None)
    out = {}
    for n in names:
        c = ms.curve(item, n) if item is not None else None
        if c is None or R.capacity not in c.thresholds:
            continue
        per_seed = c.per_seed_db[c.thresholds.index(R.capacity)]
        if len(per_seed) == E.seeds:
            out.update({(n, cfg.link.l_div, s): float(v) for s, v in enumerate(per_seed)})
    return out
