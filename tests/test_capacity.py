"""Capacity over cell radius and bandwidth: the band's ceiling against its closed form, the
headline radius, and common random numbers across radii (capacity never rises with the radius
for a fixed requirement vector)."""

import math

import numpy as np
import pytest

from xhap.config import Config, LinkConfig
from xhap.experiments import capacity, capacity_model
from xhap.experiments.base import BASELINE
from xhap.experiments.capacity_model import ceiling, drop_draws, drop_snrs, headline_radius, sweep

PER_COPY = capacity_model.res_per_copy(LinkConfig())    # 213 (256 bits, QPSK, R = 0.602)


def one_copy_users(bandwidth_hz: int, per_copy: int) -> int:
    """Users one copy each fills the band with: integer arithmetic, floor(B x 1 ms / per)."""
    return (bandwidth_hz // 1000) // per_copy


def naive_admitted(snrs, req, bandwidth_hz: int, per_copy: int) -> int:
    """A plain loop: each user's fewest copies, the cheapest users first while they fit."""
    need = sorted(next(c + 1 for c, r in enumerate(req) if x >= r)
                  for x in snrs if any(x >= r for r in req))
    used, n = 0, 0
    for c in need:
        if used + c * per_copy > bandwidth_hz // 1000:
            break
        used += c * per_copy
        n += 1
    return n


def test_ceiling_closed_form_when_every_user_needs_one_copy():
    assert PER_COPY == 213 and one_copy_users(20_000_000, 213) == 93
    rng = np.random.default_rng(3)
    req = (0.0, -5.0, -10.0)                   # every user (SNR >= 5 dB) meets s_1: one copy
    for users in (10, 60, 150):
        snr = rng.uniform(5.0, 60.0, users)
        bws = [1e6, 5e6, 10e6, 20e6]
        counts, flag = sweep([[snr]], req, bws, PER_COPY)
        for j, b in enumerate(bws):
            want = min(users, one_copy_users(int(b), PER_COPY))
            assert counts[0, 0, j] == want == ceiling(users, b, PER_COPY)
            assert flag[0, 0, j]


def test_three_copy_baseline_is_below_the_ceiling():
    """A baseline that needs 3 copies (no Rayleigh copy alone or in pairs meets the target)
    admits floor(REs / 3 copies) users: under the ceiling unless it serves every user."""
    rng = np.random.default_rng(4)
    req = (math.inf, math.inf, 0.0)
    snr = rng.uniform(5.0, 60.0, 150)
    counts, flag = sweep([[snr]], req, [20e6, 5e6], PER_COPY)
    assert counts[0, 0, 0] == (20_000 // (3 * 213)) == 31 < 93
    assert counts[0, 0, 1] == 5_000 // (3 * 213) == 7 < 23
    assert not flag.any()
    # the same vector with 10 users: all 10 fit (30 copies), the number is the users'
    counts, flag = sweep([[snr[:10]]], req, [20e6], PER_COPY)
    assert counts[0, 0, 0] == 10 and flag[0, 0, 0]
    # some users in outage (SNR below every requirement) are never counted
    counts, flag = sweep([[np.full(10, -20.0)]], req, [20e6], PER_COPY)
    assert counts[0, 0, 0] == 0 and not flag[0, 0, 0]


def test_sweep_matches_a_naive_loop_and_its_flag_the_closed_form():
    rng = np.random.default_rng(5)
    req = (32.0, 24.0, 18.0)
    drops = [[rng.uniform(5, 50, 150) for _ in range(3)] for _ in range(4)]
    bws = [1_000_000, 5_000_000, 20_000_000]
    counts, flag = sweep(drops, req, [float(b) for b in bws], PER_COPY)
    for k, per_radius in enumerate(drops):
        for i, snr in enumerate(per_radius):
            for j, b in enumerate(bws):
                n = naive_admitted(snr, req, b, PER_COPY)
                assert counts[k, i, j] == n
                assert flag[k, i, j] == (n == min(len(snr), one_copy_users(b, PER_COPY)))


def test_headline_radius_is_the_smallest_unflagged_one():
    radii = (150.0, 250.0, 400.0, 600.0)
    assert headline_radius(radii, {"a": [True, True, False, False],
                                   "b": [True, False, False, False]}) == 400.0
    assert headline_radius(radii, {"a": [True, False, True, False]}) == 250.0
    assert headline_radius(radii, {"a": [True] * 4, "b": [False] * 4}) is None
    assert headline_radius(radii, {"a": [False] * 4}) == 150.0


def test_common_random_numbers_across_radii():
    """The radii share each drop's draws: a user's distance grows with the radius (same area
    quantile) and its SNR does not rise, so admission is non-increasing in the radius for any
    fixed requirement vector (checked with the naive loop)."""
    cfg = Config()
    radii = (150.0, 250.0, 400.0, 600.0, 800.0, 1000.0, 1200.0)
    reqs = [(55.7, 35.6, 31.9), (25.8, 21.7, 18.6), (20.0, 16.0, 13.5), (0.0, -5.0, -10.0)]
    for k in range(6):
        draws = drop_draws(cfg, k)
        snrs = np.array([drop_snrs(cfg, k, r, draws) for r in radii])
        assert np.array_equal(snrs[1], drop_snrs(cfg, k, 250.0))      # the same draws
        assert (np.diff(snrs, axis=0) <= 1e-9).all()
        for req in reqs:
            for b in (5_000_000, 20_000_000):
                n = [naive_admitted(s, req, b, PER_COPY) for s in snrs]
                assert n == sorted(n, reverse=True), (k, req, b, n)
    with pytest.raises(Exception, match="d_min"):
        drop_snrs(cfg, 0, cfg.coverage.d_min_m)


class _Rt:
    """The parts of a Runtime that capacity.run reads."""

    def __init__(self, cfg, names):
        self.cfg, self.names, self.spec = cfg, names, None


class _Ex:
    def __init__(self, rt):
        self.rt = rt

    def map(self, fn, spec, tasks):
        return [fn(self.rt, *t) for t in tasks]


REQ = {BASELINE: (55.7, 35.6, 31.9), "zoh": (25.8, 21.7, 18.6), "xhap": (20.0, 16.0, 13.5)}


@pytest.fixture
def result(monkeypatch):
    monkeypatch.setattr(capacity, "requirement", lambda rt, n, c, s: REQ[n][c - 1])
    cfg = Config().replace(**{"experiments.capacity_radii_m": [1000.0, 250.0, 600.0, 150.0],
                              "experiments.capacity_bandwidths_mhz": [5.0, 10.0],
                              "experiments.capacity_drops": 6, "experiments.seeds": 2})
    rt = _Rt(cfg, ["zoh", "xhap"])
    return cfg, capacity.run(rt, _Ex(rt))


def test_run_flags_the_ceiling_and_picks_the_headline(result):
    """End to end with stated requirements: every flag against the naive loop and the closed
    form, the headline at the channel bandwidth (20 MHz, added to the sweep) and the smallest
    radius where no receiver reaches the ceiling in any drop."""
    cfg, res = result
    assert res.radii_m == (150.0, 250.0, 600.0, 1000.0)           # sorted
    assert res.bandwidths_mhz == (5.0, 10.0, 20.0) and res.headline_bandwidth_mhz == 20.0
    j = res.bandwidths_mhz.index(20.0)
    flagged_at = []
    for i, R in enumerate(res.radii_m):
        any_flag = False
        for n, req in REQ.items():
            hits, total = 0, 0
            for k in range(cfg.experiments.capacity_drops):
                snr = drop_snrs(cfg, k, R)
                a = naive_admitted(snr, req, 20_000_000, PER_COPY)
                total += a
                hits += a == min(snr.size, one_copy_users(20_000_000, PER_COPY))
            assert res.models[n].admitted[i][j] == pytest.approx(total / 6)
            assert res.models[n].ceiling_drops[i][j] == hits
            any_flag |= hits > 0
        flagged_at.append(any_flag)
    want = next((R for R, f in zip(res.radii_m, flagged_at) if not f), None)
    assert want is not None and flagged_at[0]          # these requirements bind at 150 m
    assert res.headline_radius_m == want
    js = res.to_json()
    assert js["headline"]["radius_m"] == want and js["ceiling_users"] == [23, 46, 93]
    assert js["models"]["xhap"]["at_ceiling"][0][j] is True
    i = res.radii_m.index(want)
    base = res.models[BASELINE].admitted[i][j]
    assert js["headline"]["gain"]["xhap"] == pytest.approx(
        res.models["xhap"].admitted[i][j] / base - 1)
    s = res.summary()
    assert f"r = {want:g} m" in s and "paper +59.6 %" in s
    rows = res.table().rows
    assert len(rows) == 3 * len(res.radii_m) * 3
    assert all(r[7] == (r[6] > 0) for r in rows)


def test_no_headline_when_every_radius_binds(monkeypatch):
    monkeypatch.setattr(capacity, "requirement", lambda rt, n, c, s: -50.0)
    cfg = Config().replace(**{"experiments.capacity_radii_m": [150.0, 250.0],
                              "experiments.capacity_drops": 2, "experiments.seeds": 1})
    rt = _Rt(cfg, ["zoh"])
    res = capacity.run(rt, _Ex(rt))
    assert res.headline_radius_m is None
    js = res.to_json()
    assert js["headline"]["radius_m"] is None and js["headline"]["gain"] == {}
    assert js["headline"]["at_ceiling_radii_m"] == [150.0, 250.0]
    s = res.summary()
    assert "no capacity gain is given" in s and "Headline" not in s



def test_requirement_at_l_div_is_the_min_snr_experiments():
    """The capacity experiment reuses the min-SNR search at L_div copies; a fresh search of the
    same receiver, link and seed gives the same value (the two are the same computation)."""
    from xhap.experiments import min_snr
    from xhap.experiments.capacity_model import from_min_snr
    from xhap.experiments.runtime import Runtime

    rt = Runtime.create(Config().replace(**{
        "data.duration_s": 20.0, "data.trim_head": 1000, "data.trim_tail": 1000,
        "experiments.estimators": ["zoh"], "experiments.steps": 20_000,
        "experiments.seeds": 2, "restoration.min_snr": [0.1], "experiments.deployable": False,
        "experiments.min_snr_mcs": ["qpsk:0.602"], "experiments.tol_db": 0.2}))
    done = {"min_snr": min_snr.run(rt)}
    known = from_min_snr(rt, done, [BASELINE, "zoh"])
    L = rt.cfg.link.l_div
    assert set(known) == {(n, L, s) for n in (BASELINE, "zoh") for s in range(2)}
    for (n, c, s), v in known.items():
        assert capacity.requirement(rt, n, c, s) == v
    # another threshold: nothing to reuse
    other = rt.cfg.replace(**{"restoration.capacity": 0.2})
    assert from_min_snr(_Rt(other, ["zoh"]), done, ["zoh"]) == {}
