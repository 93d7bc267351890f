"""Experiments: the executor (process pool, Dask LocalCluster) gives the serial numbers; the
quick reproduction writes every section and figure."""

import json
import math
import re

import numpy as np
import pytest
from conftest import need

from xhap.config import Config
from xhap.experiments import Executor, Runtime, burst, min_snr
from xhap.experiments.burst import force_bursts, max_tolerated
from xhap.experiments.capacity_model import admitted, drop_snrs, res_per_copy

SMALL = {"experiments.estimators": ["zoh", "linear"], "experiments.steps": 20_000,
         "experiments.sweep_steps": 20_000, "experiments.seeds": 2,
         "restoration.min_snr": [0.05, 0.2], "restoration.headline": 0.05,
         "restoration.coverage": 0.05, "search.target_plr": 1e-3,
         "experiments.stream_samples": 5000,
         "experiments.burst_lengths": [1, 3]}


@pytest.fixture(scope="module")
def rt():
    return Runtime.create(Config().replace(**SMALL))


@pytest.mark.slow
def test_one_task_per_receiver_and_seed_equals_one_per_search():
    """The min-SNR experiment's grouped task (every MCS, mode and threshold of one receiver and
    seed in one process, sharing the restorer's chained estimates) gives each value that a
    fresh runtime gives for that one search alone, in the curves' order of before (per MCS and
    mode: the baseline, then each receiver)."""
    cfg = Config().replace(**{**SMALL, "experiments.estimators": ["linear"],
                              "experiments.seeds": 1})
    res = min_snr.run(Runtime.create(cfg), Executor(1))
    assert [(c.mcs, c.mode, c.model) for c in res.curves] == [
        (m, mode, n) for m in cfg.experiments.min_snr_mcs for mode in ("paper", "deployable")
        for n in (["baseline", "linear"] if mode == "paper" else ["linear"])]
    for c in res.curves:
        if c.model == "baseline":
            continue
        alone = min_snr.point(Runtime.create(cfg), c.model, c.mcs, c.mode, 0, c.thresholds)
        assert [p[0] for p in c.per_seed_db] == alone


@pytest.mark.slow
def test_pool_equals_serial(rt):
    serial = min_snr.run(rt, Executor(1))
    ex = Executor(2)
    try:
        pooled = min_snr.run(rt, ex)
    finally:
        ex.close()
    assert serial == pooled
    q = serial.to_json()["qpsk:0.602"]
    assert {"baseline", "zoh", "linear"} == q["paper"].keys()
    assert {"zoh", "linear"} == q["deployable"].keys()
    # restoration never needs more SNR than no restoration (common random numbers)
    for n in ("zoh", "linear"):
        for b, r in zip(q["paper"]["baseline"], q["paper"][n]):
            assert r["min_snr_db"] <= b["min_snr_db"] + 1e-9


@pytest.mark.slow
def test_dask_local_cluster_equals_serial(rt):
    distributed = need("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    try:
        ex = Executor(scheduler=cluster.scheduler_address)
        try:
            dask_res = burst.run(rt, ex)
        finally:
            ex.close()
    finally:
        cluster.close()
    assert dask_res == burst.run(rt, Executor(1))


def test_force_bursts_and_max_tolerated():
    assert force_bursts(np.array([2, 10]), 3, 12).tolist() == [2, 3, 4, 10, 11]
    rows = {"1": {"effective_plr": [0.0]}, "2": {"effective_plr": [1e-6]},
            "3": {"effective_plr": [1e-3]}, "4": {"effective_plr": [0.0]}}
    assert max_tolerated(rows, 0, 1e-5) == 2


def test_burst_ranking_and_saturation():
    """held(): the longest burst per receiver from the rows (max_tolerated), 'all' where every
    restoring receiver holds the target at every length tried, 'none' where none holds it at
    the shortest; the sentences rank the separated rows and name the saturated ones."""
    from xhap.experiments.burst import BurstResult, Point

    L = (1, 2, 4, 8)

    def rows(ok_up_to):          # per threshold: the longest length that holds (0: none)
        return {str(b): {"raw_plr": 0.0,
                         "effective_plr": [0.0 if b <= u else 1e-3 for u in ok_up_to]}
                for b in L}

    pts = (Point("baseline", 20.0, "paper", 99, rows([0, 0])),
           Point("xhap", 20.0, "paper", 99, rows([8, 8])),
           Point("zoh", 20.0, "paper", 99, rows([8, 0])),
           Point("baseline", 30.0, "paper", 99, rows([0, 0])),
           Point("xhap", 30.0, "paper", 99, rows([2, 4])),
           Point("zoh", 30.0, "paper", 99, rows([1, 0])))
    res = BurstResult(L, (0.1, 0.2), 200_000, 1e-5, pts)
    held = {(h["snr_db"], h["threshold"]): h for h in res.held()}
    assert held[(20.0, 0.1)]["saturated"] == "all"
    assert held[(20.0, 0.2)]["saturated"] is None
    assert held[(30.0, 0.1)]["max_burst"] == {"baseline": 0, "xhap": 2, "zoh": 1}
    assert held[(30.0, 0.2)]["saturated"] is None
    s = res.summary()
    assert ("At 20 dB, T_thr 0.1 N every restoring receiver holds effective PLR 1e-05 at "
            "every length tried") in s and "does not rank xhap and zoh" in s
    assert "At 30 dB, T_thr 0.1 N the longest burst held: xhap 2, zoh 1, baseline 0" in s
    assert "xHAP 2-3 vs paper 2" in s and "xHAP 4-7 vs paper 5" in s
    none = BurstResult(L, (0.1,), 200_000, 1e-5,
                       (Point("zoh", 30.0, "paper", 99, rows([0])),
                        Point("xhap", 30.0, "paper", 99, rows([0]))))
    assert none.held()[0]["saturated"] == "none"
    assert "no restoring receiver holds" in none.summary()
    tie = BurstResult(L, (0.1,), 200_000, 1e-5,
                      (Point("zoh", 30.0, "paper", 99, rows([2])),
                       Point("xhap", 30.0, "paper", 99, rows([2]))))
    assert "a tie, the lengths tried do not rank them" in tie.summary()
    assert res.to_json()["points"][1]["max_burst"] == [8, 8]


def test_capacity_admission_against_a_naive_loop():
    """Admission = the most users whose copies fit: checked against trying every subset size
    with the cheapest users, and the copies each user needs by a plain loop."""
    from xhap.config import LinkConfig

    link = LinkConfig()
    per_copy = res_per_copy(link)
    assert per_copy == int(np.ceil(256 / (2 * 0.602))) == 213
    rng = np.random.default_rng(1)
    req = (55.0, 38.0, 30.0)
    for _ in range(20):
        snr = rng.uniform(10, 70, 60)
        need = []
        for x in snr:                       # the fewest copies whose requirement x meets
            c = next((k + 1 for k, r in enumerate(req) if x >= r), None)
            if c is not None:
                need.append(c)
        need.sort()
        for bw in (1e6, 5e6, 20e6):
            n, used = 0, 0
            for c in need:
                if used + c * per_copy > bw * 1e-3:
                    break
                used += c * per_copy
                n += 1
            assert admitted(snr, req, bw, per_copy) == n
    # a lower requirement never admits fewer; an unreachable copy count is never used
    snr = rng.uniform(10, 70, 200)
    assert admitted(snr, (50.0, 35.0, 27.0), 20e6, 213) >= admitted(snr, req, 20e6, 213)
    assert admitted(snr, (math.inf,) * 3, 20e6, 213) == 0


def test_capacity_drops_follow_the_link_budget():
    """Drop SNRs: uniform over the disc's area, and their median at a distance near the
    budget's (LOS/NLOS mixture): checked through the coverage probability at 0 margin."""
    from xhap.coverage.budget import coverage_probability

    cfg = Config().replace(**{"experiments.capacity_users": 20000})
    for R in (250.0, 800.0):
        snr = drop_snrs(cfg, 0, R)
        assert snr.shape == (20000,)
        # share of users above S equals the area average of p_cov(d, S) over the disc
        r = np.linspace(cfg.coverage.d_min_m, R, 4001)
        for S in (10.0, 20.0, 30.0, 40.0):
            p = coverage_probability(r, S, cfg.coverage)
            want = np.trapezoid(p * r, r) / np.trapezoid(r, r)
            assert (snr >= S).mean() == pytest.approx(want, abs=0.015)
        assert not np.array_equal(snr, drop_snrs(cfg, 1, R))


@pytest.mark.slow
def test_quick_reproduction_report(tmp_path):
    from xhap.reproduce import run_all

    res = run_all(Config(), tmp_path, quick=True, progress=lambda m: None)
    data = json.loads((tmp_path / "results.json").read_text())
    assert {"model_table", "min_snr", "coverage", "fec_models", "mcs", "burst", "capacity",
            "codec", "closed_loop", "config", "versions"} <= data.keys()
    q = data["min_snr"]["qpsk:0.602"]["paper"]
    assert {"baseline", "xhap", "tcn", "convlstmtran", "zoh", "linear", "ridge"} <= q.keys()
    assert {"threshold", "min_snr_db", "spread_db"} <= q["xhap"][0].keys()
    html = (tmp_path / "report.html").read_text()
    for title in ("Table II", "Minimum SNR", "Coverage", "MCS", "burst", "Network capacity",
                  "under both FEC models", "Perceptually coded streams",
                  "Which receiver to use", "Data: the reported sessions",
                  "The receivers inside the teleoperation loop"):
        assert title in html
    figs = re.findall(r'alt="([a-z_]+)"', html)
    assert set(figs) == {"estimated_vs_truth", "mse_models", "rolling_mse",
                         "restoration_rate_vs_threshold", "easy_hard", "force_dynamics",
                         "snr_vs_threshold", "cell_edge", "mcs_all", "burst_error",
                         "network_capacity", "capacity_radius", "horizon",
                         "codec_rate_distortion", "closed_loop_transparency",
                         "closed_loop_energy", "closed_loop_delay"}
    assert html.count("paper") > 20
    # no raw-loss floor: "≤" in the min-SNR and FEC sections only where a search stopped at
    # search.lo_db (the row's at_lo_bound), with that reason
    bounded = any(r["at_lo_bound"] for modes in data["min_snr"].values()
                  for rows in modes.values() for rs in rows.values() for r in rs)
    secs = {t: html[html.index(f"<h2>{t}"):].split("</section>")[0]
            for t in ("Minimum SNR versus", "Minimum SNR and coverage under both FEC models")}
    for sec in secs.values():
        assert ("≤" in sec) == ("search.lo_db reached" in sec) and "floor" not in sec
    assert ("≤" in secs["Minimum SNR versus"]) == bounded
    assert res["seconds"] < 600
    _check_values(data)
    cl = data["closed_loop"]
    assert all(r["min_energy_j"] >= -1e-6 for r in cl["rows"] if r["passivity"] == "tdpa")
    assert {r["model"] for r in cl["rows"]} == set(q) - {"baseline"}
    for name in ("model_table", "min_snr", "coverage", "fec_models", "mcs", "burst", "capacity"):
        lines = (tmp_path / f"{name}.csv").read_text().splitlines()
        assert len(lines) >= 2 and "," in lines[0]
    _check_csv_rows(tmp_path, data)


def _csv(path) -> dict:
    """{first column: {header: cell}} of a CSV the run wrote."""
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {r[next(iter(r))]: r for r in rows}


def _check_csv_rows(out, data):
    """The CSVs carry results.json's numbers, each under its own column: Table II's five per
    receiver, and each receiver's required SNR and cell edge, which the closed form of Eq. 32
    puts at the 0.99 coverage target."""
    from test_coverage import hand_p_cov

    table = _csv(out / "model_table.csv")
    assert set(table) == set(data["model_table"]["table"])
    for name, m in data["model_table"]["table"].items():
        for k in ("mse", "restoration_005", "restoration_01", "rel_restoration_10",
                  "rel_restoration_20"):
            assert float(table[name][k]) == pytest.approx(m[k], rel=1e-12), (name, k)
        assert int(table[name]["params"]) == m["params"]
    z = float(table["zoh"]["mse"])
    assert z == pytest.approx(data["model_table"]["table"]["zoh"]["mse"], rel=1e-12) and z > 0
    cov = _csv(out / "coverage.csv")
    assert set(cov) == set(data["coverage"]["models"])
    for name, r in data["coverage"]["models"].items():
        snr, d = float(cov[name]["snr_req_db"]), float(cov[name]["d_max_m"])
        assert snr == pytest.approx(r["snr_req_db"], rel=1e-12)
        assert d == pytest.approx(r["d_max_m"], rel=1e-12)
        if d < 5000.0:                                  # inside the searched range
            assert hand_p_cov(d, snr) == pytest.approx(0.99, abs=1e-4), name


def _check_values(data):
    """Properties the numbers must have whatever the estimators: restoration never needs more
    SNR than none (common random numbers), coverage grows as the required SNR falls, effective
    PLR falls with the threshold and grows with the burst length, capacity grows with the band."""
    for mcs, modes in data["min_snr"].items():
        base = {r["threshold"]: r["min_snr_db"] for r in modes["paper"]["baseline"]}
        for name, rows in modes["paper"].items():
            for r in rows:
                assert r["min_snr_db"] <= base[r["threshold"]] + 1e-9, (mcs, name, r)
    cov = sorted(data["coverage"]["models"].values(), key=lambda r: r["snr_req_db"])
    d = [r["d_max_m"] for r in cov]
    assert d == sorted(d, reverse=True)
    for p in data["mcs"]["points"]:
        e = p["effective_plr"]
        assert all(a >= b - 1e-12 for a, b in zip(e, e[1:])) and e[0] <= p["raw_plr"] + 1e-12
    for p in data["burst"]["points"]:
        if p["model"] == "baseline":
            by = sorted(p["by_length"].items(), key=lambda kv: int(kv[0]))
            raw = [v["raw_plr"] for _, v in by]
            assert raw == sorted(raw)
    fec = data["fec_models"]["mcs"]["qpsk:0.602"]
    for name, r in fec.items():      # restoration never needs more SNR, under either model
        assert r["nr_ldpc_db"] <= fec["baseline"]["nr_ldpc_db"] + 1e-9, name
        assert r["nr_ldpc_dmax_m"] >= fec["baseline"]["nr_ldpc_dmax_m"] - 1e-6, name
    cap = data["capacity"]["models"]
    ceil = data["capacity"]["ceiling_users"]
    for name, r in cap.items():                  # admitted[radius][bandwidth]
        for row in r["admitted"]:                # grows with the band, never above its ceiling
            assert row == sorted(row), name
            assert all(a <= c + 1e-9 for a, c in zip(row, ceil)), name
        for col in zip(*r["admitted"]):          # falls with the radius (common draws)
            assert list(col) == sorted(col, reverse=True), name
        assert len(r["ci95"]) == len(r["admitted"]) == len(r["at_ceiling"])
    head = data["capacity"]["headline"]
    j = data["capacity"]["bandwidths_mhz"].index(head["bandwidth_mhz"])
    free = [R for i, R in enumerate(data["capacity"]["radii_m"])
            if not any(r["at_ceiling"][i][j] for r in cap.values())]
    assert head["radius_m"] == (min(free) if free else None)
    # a receiver that needs no more SNR than none at every copy count admits no fewer users
    for r in cap.values():
        need, base = r["min_snr_per_copies_db"], cap["baseline"]["min_snr_per_copies_db"]
        if all(b is None or (x is not None and x <= b) for x, b in zip(need, base)):
            for mine, theirs in zip(r["admitted"], cap["baseline"]["admitted"]):
                assert all(a >= b for a, b in zip(mine, theirs))
    z = data["model_table"]["table"]["zoh"]
    assert 0 < z["mse"] and 0 <= z["restoration_005"] <= z["restoration_01"] <= 1
    assert data["data"]["overall"]["samples"] > 0


@pytest.mark.slow
def test_min_snr_marks_a_bound_only_at_lo_db(rt):
    """No raw-loss floor: a quick run's values are measurements (no "≤") unless a search
    stopped at search.lo_db, which then carries its reason into the JSON and the report."""
    from xhap.experiments.base import ReportContext

    res = min_snr.run(rt, Executor(1))
    data = res.to_json()
    flagged = [r for modes in data.values() for rows in modes.values() for rs in rows.values()
               for r in rs if r["at_lo_bound"]]
    html = res.section(ReportContext(rt.cfg))
    assert ("≤" in html) == bool(flagged)
    assert not flagged and "floor" not in html and "raw_floor_db" not in str(data)
    for modes in data.values():
        for rows in modes.values():
            for rs in rows.values():
                assert all(v > rt.cfg.search.lo_db for r in rs for v in r["per_seed_db"])
    # the same search with its lower end where the receivers already meet the target
    lo = res.curve("qpsk:0.602", "zoh").per_seed_db[0][0] + 0.25       # seed 0, T = 0.05
    assert lo < res.curve("qpsk:0.602", "baseline").per_seed_db[0][0]
    cfg = rt.cfg.replace(**{"search.lo_db": lo, "experiments.min_snr_mcs": ["qpsk:0.602"],
                            "experiments.seeds": 1, "experiments.deployable": False,
                            "experiments.estimators": ["zoh"], "restoration.min_snr": [0.05],
                            "restoration.headline": 0.05, "restoration.coverage": 0.05})
    high = min_snr.run(Runtime.create(cfg), Executor(1))
    zoh = high.curve("qpsk:0.602", "zoh")
    assert zoh.at_lo_bound[0] and zoh.mean_db[0] == lo
    assert not high.curve("qpsk:0.602", "baseline").at_lo_bound[0]
    html = high.section(ReportContext(cfg))
    assert f"≤ {lo:.2f}" in html and "search.lo_db reached" in html
    row = high.to_json()["qpsk:0.602"]["paper"]["zoh"][0]
    assert row["at_lo_bound"] and row["bound"].startswith("search.lo_db reached")
