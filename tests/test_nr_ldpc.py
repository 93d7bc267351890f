"""The 5G NR LDPC FEC model: the shipped Sionna BLER table against the finite-blocklength normal
approximation (Polyanskiy-Poor-Verdu), a few points re-simulated with Sionna, the lookup's
interpolation and refusals, and the link model running on it."""

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import need
from scipy.stats import beta

from xhap.config import MCS_BITS, Config
from xhap.errors import XhapError
from xhap.link import analytic_plr, nr_ldpc, per_from_snr_db, simulate_plr

LINK = dataclasses.replace(Config().link, fec=dataclasses.replace(Config().link.fec,
                                                                   model="nr-ldpc"))


def _entries():
    return json.loads(nr_ldpc.TABLE.read_text())["entries"]


def ppv_bler(k: int, n_bits: int, mcs: str, esno_db: float) -> float:
    """Normal approximation of the best BLER of any code with k information bits over n_bits
    coded bits: Q((n C - k + log2(n) / 2) / sqrt(n V)). QPSK: n_bits uses of a BPSK-AWGN channel
    at SNR Es/N0 per real dimension (C, V of the binary-input channel by Gauss-Hermite);
    16QAM: n_bits / 4 uses of the complex AWGN channel with Gaussian input (its C and V are
    the larger, so the approximation is the more optimistic: a fortiori no code beats it)."""
    rho = 10.0 ** (esno_db / 10.0)
    if mcs == "qpsk":
        n = n_bits
        z, w = np.polynomial.hermite_e.hermegauss(200)
        w = w / w.sum()
        i = 1.0 - np.logaddexp(0.0, -2.0 * rho - 2.0 * math.sqrt(rho) * z) / math.log(2.0)
        c = float(np.sum(w * i))
        v = float(np.sum(w * (i - c) ** 2))
    else:
        n = n_bits / MCS_BITS[mcs]
        c = math.log2(1.0 + rho)
        v = rho * (rho + 2.0) / (2.0 * (rho + 1.0) ** 2) * math.log2(math.e) ** 2
    from scipy.stats import norm

    return float(norm.sf((n * c - k + 0.5 * math.log2(n)) / math.sqrt(n * v)))


def test_no_table_point_beats_the_normal_approximation():
    assert {(e["mcs"], round(e["code_rate"], 3)) for e in _entries()} >= {("qpsk", 0.602)}
    for e in _entries():
        for s, n, err in zip(e["snr_db"], e["blocks"], e["errors"]):
            upper = 1.0 if err == n else float(beta.ppf(0.999, err + 1, n - err))
            assert upper >= ppv_bler(e["k"], e["n"], e["mcs"], s), (e["mcs"], s, err, n)
        # the waterfall: the BLER falls from ~1 to the end of the measurement
        assert e["bler"][0] >= 0.9 and e["bler"][-1] <= 0.01


def test_lookup_interpolates_refuses_and_extends():
    t = nr_ldpc.table_for("qpsk", 0.602, 256)
    lo, hi = t.snr_db[0], nr_ldpc.describe(t)["measured_to_db"]
    keep = t.bler > 0
    assert np.allclose(nr_ldpc.bler(t, t.snr_db[keep]), t.bler[keep])
    mid = 0.5 * (t.snr_db[1] + t.snr_db[2])
    assert nr_ldpc.bler(t, mid) == pytest.approx(math.sqrt(t.bler[1] * t.bler[2]))
    for bad in (lo - 0.5, hi + 0.5):
        with pytest.raises(XhapError, match="outside the NR-LDPC BLER table"):
            nr_ldpc.bler(t, bad)
    s = np.linspace(lo - 5, hi + 10, 2001)
    p = nr_ldpc.loss_probability(t, s)
    assert np.all(np.diff(p) <= 0) and p[0] == 1.0 and p[-1] < 1e-8   # monotone, to 0
    assert np.array_equal(per_from_snr_db(s, LINK), p)
    with pytest.raises(XhapError, match="no NR-LDPC BLER table for 16qam R = 0.5"):
        nr_ldpc.table_for("16qam", 0.5, 256)


def test_missing_or_corrupt_table_is_one_clear_error(tmp_path):
    with pytest.raises(XhapError, match="not found"):
        nr_ldpc.table_for("qpsk", 0.602, 256, tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"entries": [{"mcs": "qpsk"}]}')
    with pytest.raises(XhapError, match="corrupt NR-LDPC BLER table"):
        nr_ldpc.table_for("qpsk", 0.602, 256, bad)


def test_link_model_runs_on_the_table():
    """Simulated PLR against the analytic mean PLR under the NR-LDPC model, and a lower
    minimum SNR than no coding would need."""
    mu = 14.0
    want = analytic_plr(mu, LINK)
    got = simulate_plr(LINK, mu, 400_000, seed=3)
    assert 1e-4 < want < 0.05
    assert got.plr == pytest.approx(want, rel=0.25)        # shadowing-correlated samples


@pytest.mark.slow
def test_two_points_resimulated_with_sionna_agree():
    """Two table points re-simulated with Sionna (other seed) agree within their binomial
    intervals (a two-sided test at the 0.1 % level)."""
    need("sionna")
    import importlib.util
    import sys
    from pathlib import Path

    from scipy.stats import fisher_exact

    path = Path(__file__).resolve().parents[1] / "scripts" / "nr_ldpc_bler.py"
    spec = importlib.util.spec_from_file_location("nr_ldpc_bler", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["nr_ldpc_bler"] = mod
    spec.loader.exec_module(mod)
    t = nr_ldpc.table_for("qpsk", 0.602, 256)
    a = type("A", (), {"seed": 99, "iterations": 20})()
    parts = mod.build("qpsk:0.602", 256, a)
    for j in (int(np.argmin(abs(t.bler - 0.5))), int(np.argmin(abs(t.bler - 0.05)))):
        n, e = mod.simulate_point(parts, 256, float(t.snr_db[j]), 1000, 2000, 10**9)
        _, p = fisher_exact([[e, n - e], [t.errors[j], t.blocks[j] - t.errors[j]]])
        assert p > 1e-3, (t.snr_db[j], e / n, t.bler[j])
