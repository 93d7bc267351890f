"""CLI contract of the link and coverage commands, and their bad-input handling."""

import json
import subprocess
import sys

import pytest

from xhap.cli.main import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_link_plr_json(capsys):
    code, out, _ = run_cli(capsys, "link", "plr", "--snr-db", "20", "--steps", "20000", "--json")
    assert code == 0
    d = json.loads(out)
    assert {"plr", "lost", "steps"} <= d.keys()
    assert d["steps"] == 20000 and d["plr"] == d["lost"] / 20000


def test_link_min_snr_json(capsys):
    code, out, _ = run_cli(capsys, "link", "min-snr", "--target-plr", "1e-3", "--steps",
                           "20000", "--seeds", "2", "--json")
    assert code == 0
    d = json.loads(out)
    assert {"min_snr_db", "seeds", "spread_db"} <= d.keys() and d["seeds"] == 2
    # against the closed form: the SNR at which the stationary mean PLR is the target
    # (20,000 steps allow 20 losses, so the estimate carries a few tenths of a dB of noise)
    from xhap.config import Config
    from xhap.link.calibrate import analytic_min_snr

    assert abs(d["min_snr_db"] - analytic_min_snr(Config().link, 1e-3)) < 1.5
    assert min(d["per_seed_db"]) <= d["min_snr_db"] <= max(d["per_seed_db"])


def test_coverage_json_and_curve(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "coverage", "--snr-req-db", "30.82", "--json")
    d = json.loads(out)
    assert code == 0 and {"d_max_m", "pl_max_db"} <= d.keys()
    code, out, _ = run_cli(capsys, "coverage", "curve", "--snr-req-db", "30", "20", "--out",
                           str(tmp_path))
    assert code == 0
    lines = (tmp_path / "coverage_curve.csv").read_text().splitlines()
    assert lines[0].startswith("distance_m,") and len(lines) > 100
    assert (tmp_path / "coverage_curve.png").stat().st_size > 1000


BAD = [
    ["link", "plr", "--snr-db", "20", "--rho", "1.0"],
    ["link", "plr", "--snr-db", "20", "--rho", "-0.1"],
    ["link", "plr", "--snr-db", "20", "--code-rate", "0"],
    ["link", "plr", "--snr-db", "20", "--code-rate", "1.5"],
    ["link", "plr", "--snr-db", "20", "--mcs", "64qam"],
    ["link", "plr", "--snr-db", "20", "--steps", "0"],
    ["link", "plr", "--snr-db", "nan"],
    ["link", "plr", "--snr-db", "inf"],
    ["link", "min-snr", "--target-plr", "1.5"],
    ["link", "min-snr", "--target-plr", "0"],
    ["coverage", "--snr-req-db", "30", "--target", "1"],
    ["coverage", "--snr-req-db", "nan"],
]


@pytest.mark.parametrize("argv", BAD)
def test_bad_input_one_line_exit_2(argv):
    r = subprocess.run([sys.executable, "-m", "xhap", *argv], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_bad_config_key_names_key(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[link]\nrhoo = 0.5\n")
    r = subprocess.run([sys.executable, "-m", "xhap", "link", "plr", "--snr-db", "20",
                        "--config", str(cfg)], capture_output=True, text=True)
    assert r.returncode == 2 and "link.rhoo" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_curve_writes_nothing(tmp_path):
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "xhap", "coverage", "curve", "--snr-req-db", "30",
                        "--target", "2", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and not out.exists()
