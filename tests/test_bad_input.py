"""The bad-input harness: every command of the CLI with bad values for its options. Each case
must exit 2 with exactly one line on stderr, no traceback, no RuntimeWarning, and write nothing
(the working folder's listing and the shipped weights' hashes unchanged). A command the CLI has
and this table lacks fails ``test_every_command_is_in_the_harness``."""

import argparse
import hashlib
import io
import json
import os
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from conftest import need

from xhap.cli.main import build_parser, main
from xhap.estimators import WEIGHTS_DIR

NAN, INF = "nan", "inf"


def commands() -> set[str]:
    def walk(parser, prefix):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        out = set()
        if prefix and parser.get_default("func") is not None:
            out.add(" ".join(prefix))
        for s in subs:
            for name, sp in s.choices.items():
                out |= walk(sp, prefix + [name])
        return out

    return walk(build_parser(), [])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    (d / "empty.csv").write_text("")
    (d / "text.txt").write_text("hello\n")
    (d / "trunc.csv").write_text("MP_x,MP_y,MP_z,MV_x,MV_y,MV_z,SF_x,SF_y,SF_z\n1,2,3,4,5\n")
    (d / "nan.csv").write_text("MP_x,MP_y,MP_z,MV_x,MV_y,MV_z,SF_x,SF_y,SF_z\n"
                               + "1,2,3,4,5,6,7,8,nan\n" * 3)
    np.savez(d / "wrong.npz", t=np.zeros((4, 2)), pos=np.zeros((4, 3)), vel=np.zeros((4, 3)),
             force=np.zeros((4, 3)))
    np.savez(d / "metalist.npz", t=np.arange(4) / 1e3, pos=np.zeros((4, 3)),
             vel=np.zeros((4, 3)), force=np.zeros((4, 3)), meta=np.array("[1, 2]"))
    np.savez(d / "two.npz", t=np.arange(2) / 1e3, pos=np.zeros((2, 3)), vel=np.zeros((2, 3)),
             force=np.zeros((2, 3)))
    np.savez(d / "strcontact.npz", t=np.arange(4) / 1e3, pos=np.zeros((4, 3)),
             vel=np.zeros((4, 3)), force=np.zeros((4, 3)), contact=np.array(["a"] * 4))
    np.savez(d / "good.npz", t=np.arange(50) / 1e3, pos=np.zeros((50, 3)),
             vel=np.zeros((50, 3)), force=np.ones((50, 3)))
    (d / "bad.toml").write_text("[link]\nrho = 2.0\n")
    (d / "broken.toml").write_text("[link\n")
    (d / "dir").mkdir()
    w = d / "weights"
    w.mkdir()
    (w / "xhap.safetensors").write_bytes(b"\x00" * 32)
    (w / "xhap.json").write_text(json.dumps({"model": "xhap", "window": 20}))
    (w / "tcn.safetensors").write_bytes(b"junk")
    (w / "tcn.json").write_text("{not json")
    return d


def cases(f: Path) -> dict[str, list[tuple[list[str], str]]]:
    """command -> [(argv after the command, a phrase the one error line must contain)]."""
    out = str(f / "never")
    return {
        "reproduce": [(["--config", str(f / "nope.toml"), "--out", out], "not found"),
                      (["--config", str(f / "bad.toml"), "--out", out], "link.rho"),
                      (["--config", str(f / "broken.toml"), "--out", out], "invalid TOML"),
                      (["--data", str(f / "dir"), "--out", out], "no recognised session"),
                      (["--world", "mars", "--out", out], "invalid choice")],
        "experiment": [(["nope", "--out", out], "unknown experiment 'nope'"),
                       (["models", "--config", str(f / "dir"), "--out", out], "cannot read")],
        "data generate": [(["--out", out, "--repetitions", "0"], "must be positive"),
                          (["--out", out, "--duration-s", NAN], "must be finite"),
                          (["--out", out, "--duration-s", "1e9"], "must be <="),
                          (["--out", out, "--seed", "-1"], "seed"),
                          (["--out", out, "--activities", "walking"], "unknown activity"),
                          (["--out", str(f / "text.txt")], "not a folder"),
                          (["--out", out, "--format", "xls"], "invalid choice")],
        "data index": [([str(f / "nowhere")], "no such dataset"),
                       ([str(f / "dir")], "no recognised session"),
                       ([str(f / "text.txt")], "a dataset is a folder")],
        "data inspect": [([str(f / "nowhere.csv")], "no such file"),
                         ([str(f / "empty.csv")], "not a recognised trace"),
                         ([str(f / "trunc.csv")], "truncated row"),
                         ([str(f / "nan.csv")], "non-finite"),
                         ([str(f / "wrong.npz")], "2 dimensions"),
                         ([str(f / "metalist.npz")], "JSON object"),
                         ([str(f / "two.npz")], "too short"),
                         ([str(f / "strcontact.npz")], "not numeric"),
                         ([str(f / "text.txt")], "not a recognised trace")],
        "data plot": [([str(f / "nowhere.csv"), "--out", out + ".png"], "no such file"),
                      ([str(f / "wrong.npz"), "--out", out + ".png"], "2 dimensions"),
                      ([str(f / "text.txt"), "--out", out + ".png", "--seconds", "-1"],
                       "must be >"),
                      ([str(f / "text.txt"), "--out", out + ".png", "--start-s", INF],
                       "must be finite"),
                      ([str(f / "good.npz"), "--out", str(f / "good.npz")], "is an input"),
                      ([str(f / "good.npz"), "--out", "/proc/x.png"], "cannot write there")],
        "models": [(["--bogus"], "unrecognized arguments")],
        "codec run": [(["--k", "-1"], "must be >="),
                      (["--k", NAN], "must be finite"),
                      (["--samples", "-3"], "must be >= 0"),
                      (["--model", "predictive", "--predictor", "nope"], "unknown model"),
                      ([str(f / "nowhere.csv")], "no such dataset"),
                      (["--model", "zip"], "invalid choice")],
        "train": [(["--model", "nope", "--out", out], "unknown model"),
                  (["--model", "zoh", "--out", out], "nothing to train"),
                  (["--model", "xhap", "--recipe", "fastest", "--out", out], "invalid choice"),
                  (["--model", "xhap", "--output", "ratio", "--out", out], "invalid choice"),
                  (["--model", "ridge", "--epochs", "0", "--out", out], "must be positive"),
                  (["--model", "ridge", "--budget-min", "-5", "--out", out], "must be positive"),
                  (["--model", "ridge", "--budget-min", NAN, "--out", out], "must be finite"),
                  (["--model", "ridge", "--data", str(f / "nowhere"), "--out", out],
                   "no such dataset"),
                  (["--out", out], "one of the arguments --model --all is required"),
                  (["--model", "xhap", "--out", str(f / "weights")], "already holds a trained"),
                  (["--model", "xhap", "--out", str(f / "text.txt")], "not a folder")],
        "evaluate": [(["--models", ""], "names no model"),
                     (["--models", "xhap,nope"], "unknown model 'nope'"),
                     (["--models", "tcn", "--weights-dir", str(f / "nowhere")],
                      "weights folder not found"),
                     (["--models", "xhap", "--weights-dir", str(f / "weights")],
                      "corrupt weights"),
                     (["--models", "tcn", "--weights-dir", str(f / "weights")],
                      "corrupt manifest"),
                     (["--stride", "0"], "must be positive"),
                     (["--latency-calls", "x"], "must be an integer")],
        "link plr": [(["--snr-db", NAN], "must be finite"),
                     (["--snr-db", "20", "--steps", "1e17"], "would take about"),
                     (["--snr-db", "-inf"], "must be finite"),
                     (["--snr-db", "1e300"], "must be <="),
                     (["--snr-db=-1e300"], "must be >="),
                     (["--snr-db", "20", "--steps", "0"], "must be positive"),
                     (["--snr-db", "20", "--steps", "2.5"], "must be an integer"),
                     (["--snr-db", "20", "--code-rate", "0"], "code_rate"),
                     (["--snr-db", "20", "--mcs", "64qam"], "link.mcs"),
                     (["--snr-db", "20", "--rho", "1"], "link.rho"),
                     (["--snr-db", "x"], "must be a number"),
                     (["--snr-db", "20", "--workers=-1"], "must be non-negative")],
        "link min-snr": [(["--target-plr", "1e-300"], "cannot be observed"),
                        (["--workers", "x"], "must be an integer"),
                         (["--scheduler", "foo", "--seeds", "2"], "--scheduler 'foo'"),
                         (["--target-plr", "0"], "must be >"),
                         (["--target-plr", "2"], "must be <="),
                         (["--steps", "1e99", "--seeds", "1"], "must be an integer"),
                         (["--seeds", "0"], "must be positive")],
        "link bler": [([], "pass --fec nr-ldpc"),
                      (["--fec", "turbo"], "link.fec.model"),
                      (["--fec", "nr-ldpc", "--snr-db", "50"], "outside the NR-LDPC BLER"),
                      (["--fec", "nr-ldpc", "--mcs", "bpsk", "--code-rate", "0.3"],
                       "no NR-LDPC BLER table")],
        "link calibrate": [(["--fec", "nr-ldpc"], "no free parameter"),
                           (["--target-db", "500"], "must be <="),
                           (["--target-db", "150"], "no FEC gain"),
                           (["--target-db", NAN], "must be finite")],
        "coverage": [(["--snr-req-db", NAN], "must be finite"),
                     (["--snr-req-db", "190"], "not met even at"),
                     (["--snr-req-db", "30", "--target", "1.5"], "coverage.target"),
                     ([], "required: --snr-req-db")],
        "coverage curve": [(["--snr-req-db", "30", "--out", str(f / "text.txt")],
                            "not a folder"),
                           (["--snr-req-db", INF, "--out", out], "must be finite")],
        "export": [(["--model", "zoh", "--out", out + ".onnx"], "export to ONNX"),
                   (["--model", "xhap", "--out", out + ".txt"], "must end in .onnx"),
                   (["--model", "xhap", "--out", str(f / "nodir" / "x.onnx")],
                    "no such folder"),
                   (["--model", "xhap", "--out", str(f / "weights" / "xhap.onnx")],
                    "not an ONNX export manifest"),
                   (["--model", "tcn", "--format", "c", "--out", str(f)], "libxhap runs"),
                   (["--model", "ridge", "--format", "c", "--out", str(f / "nodir")],
                    "no such folder"),
                   (["--model", "zoh", "--format", "c", "--window", "0", "--out", str(f)],
                    "must be positive"),
                   (["--model", "zoh", "--format", "c", "--window", "300", "--parents",
                     "--out", str(f / "new" / "dir")], "windows of 1..256"),
                   (["--model", "ridge", "--format", "c", "--window", "50", "--out", str(f)],
                    "trained with window 20"),
                   (["--model", "xhap", "--window", "20", "--out", out + ".onnx"],
                    "--window is for --format c")],
        "bench latency": [(["--models", ""], "names no model"),
                          (["--models", "nope"], "unknown model"),
                          (["--backends", "cuda"], "unknown backend"),
                          (["--calls", "-3"], "must be positive"),
                          (["--calls", "1e12"], "is more than")],
        "teleop serve": [(["--to", "127.0.0.1:x"], "expected HOST:PORT"),
                         (["--to", "127.0.0.1:99999"], "outside 0-65535"),
                         (["--to", "127.0.0.1:9", "--seconds", "1e308"], "must be <="),
                         (["--to", "127.0.0.1:9", "--trace", str(f / "text.txt")],
                          "not a recognised trace")],
        "teleop emulate": [(["--listen", "x", "--to", "127.0.0.1:9"], "expected HOST:PORT"),
                           (["--listen", "127.0.0.1:0", "--to", "127.0.0.1:9", "--packets",
                             "1e15"], "of memory"),
                           (["--listen", "127.0.0.1:0", "--to", "127.0.0.1:9",
                             "--packets", "0"], "must be positive"),
                           (["--listen", "127.0.0.1:0", "--to", "127.0.0.1:9",
                             "--snr-db", NAN], "must be finite")],
        "teleop operator": [(["--listen", "127.0.0.1:0", "--model", "nope"], "unknown model"),
                            (["--listen", "127.0.0.1:0", "--threshold", "-1"], "must be >"),
                            (["--listen", "127.0.0.1:0", "--model", "zoh", "--backend",
                              "native"], "runs on numpy")],
        "teleop demo": [(["--seconds", "1e308"], "must be <="),
                        (["--seconds", "0"], "must be >="),
                        (["--threshold", "-1"], "must be >"),
                        (["--model", "zoh", "--backend", "native"], "runs on numpy"),
                        (["--data", str(f / "nowhere")], "no such dataset"),
                        (["--codec", "zip"], "invalid choice"),
                        (["--codec", "deadband", "--k", "-0.1"], "must be >="),
                        (["--model", "tcn", "--backend", "c"], "libxhap runs"),
                        (["--model", "ridge", "--backend", "c", "--codec", "deadband"],
                         "--backend c runs the raw stream"),
                        (["--model", "best", "--backend", "c", "--codec", "deadband"],
                         "--backend c runs the raw stream")],
        "loop run": [(["--activity", "nope"], "unknown activity"),
                     (["--model", "nope"], "unknown model"),
                     (["--snr-db", NAN], "must be finite"),
                     (["--loss", "snr"], "needs --snr-db"),
                     (["--loss", "zip", "--snr-db", "3"], "zip"),
                     (["--delay-ms", "0"], "must be >="),
                     (["--out", str(f / "nowhere" / "x.npz")], "does not exist"),
                     (["--out", str(f / "x.csv")], ".npz")],
        "config show": [(["--config", str(f / "bad.toml")], "link.rho"),
                        (["--config", str(f / "dir")], "cannot read")],
    }


def _hashes() -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(WEIGHTS_DIR.rglob("*")) if p.is_file()}


def _contents(d: Path) -> dict:
    """Every file under ``d`` with its sha256: an input overwritten in place shows here."""
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(d.rglob("*")) if p.is_file()}


def _run(argv: list[str]) -> tuple[int, str]:
    err, out = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(out), warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


def test_every_command_is_in_the_harness(files):
    assert set(cases(files)) == commands()


@pytest.mark.slow
def test_every_bad_input_is_one_line_exit_2_nothing_written(files, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before_w, before_f = _hashes(), _contents(files)
    failures = []
    for cmd, items in cases(files).items():
        for argv, needle in items:
            full = cmd.split() + argv
            code, err = _run(full)
            lines = [ln for ln in err.splitlines() if ln.strip()]
            ok = (code == 2 and len(lines) == 1 and needle in lines[0]
                  and "Traceback" not in err and "Warning" not in err)
            if not ok:
                failures.append(f"xhap {' '.join(full)} -> exit {code}: {err.strip()!r}")
    assert not failures, "\n".join(failures)
    assert _hashes() == before_w                       # the shipped weights untouched
    assert _contents(files) == before_f                # the inputs byte for byte, nothing new
    assert os.listdir(tmp_path) == []                  # nothing in the working folder


@pytest.mark.slow
def test_malformed_trace_and_weights_files_never_crash(tmp_path):
    hyp = need("hypothesis")
    st = hyp.strategies

    @hyp.settings(max_examples=40, deadline=None)
    @hyp.given(st.binary(max_size=400), st.sampled_from([".csv", ".npz", ".txt"]))
    def trace_file(data, suffix):
        p = tmp_path / f"t{suffix}"
        p.write_bytes(data)
        code, err = _run(["data", "inspect", str(p)])
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err

    @hyp.settings(max_examples=30, deadline=None)
    @hyp.given(st.lists(st.lists(st.sampled_from(["1", "-2.5", "nan", "", "x", "1e400"]),
                                 min_size=1, max_size=11), min_size=1, max_size=6))
    def tum_rows(rows):
        p = tmp_path / "r.csv"
        body = "\n".join(",".join(r) for r in rows)
        p.write_text("MP_x,MP_y,MP_z,MV_x,MV_y,MV_z,SF_x,SF_y,SF_z\n" + body + "\n")
        code, err = _run(["data", "inspect", str(p)])
        assert code in (0, 2) and "Traceback" not in err
        if code == 2:
            assert len(err.strip().splitlines()) == 1

    @hyp.settings(max_examples=25, deadline=None)
    @hyp.given(st.binary(max_size=300), st.dictionaries(
        st.sampled_from(["model", "window", "config", "x"]),
        st.one_of(st.integers(-3, 50), st.text(max_size=5), st.none()), max_size=4))
    def weights(blob, manifest):
        w = tmp_path / "w"
        w.mkdir(exist_ok=True)
        (w / "ridge.safetensors").write_bytes(blob)
        (w / "ridge.json").write_text(json.dumps(manifest))
        code, err = _run(["evaluate", "--models", "ridge", "--weights-dir", str(w),
                          "--latency-calls", "1", "--stride", "1000"])
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err

    trace_file()
    tum_rows()
    weights()


class _Simulated(BaseException):
    """Raised where a command would simulate the default dataset."""


@pytest.mark.slow
def test_bad_input_is_refused_before_any_data_is_simulated(files, tmp_path, monkeypatch):
    """On an empty cache, every case of the harness is refused before the default dataset is
    simulated (over two minutes on a fresh machine): the simulator is replaced by a tripwire,
    and each refusal must come within a bound far below a simulation's time (a bound of the
    harness, not a speed test)."""
    import time

    import xhap.traces.dataset as dataset

    def tripwire(*a, **k):
        raise _Simulated

    monkeypatch.setenv("XHAP_CACHE", str(tmp_path / "empty-cache"))
    monkeypatch.setattr(dataset, "generate", tripwire)
    monkeypatch.chdir(tmp_path)
    failures = []
    for cmd, items in cases(files).items():
        for argv, needle in items:
            full = cmd.split() + argv
            t0 = time.monotonic()
            try:
                code, err = _run(full)
            except _Simulated:
                failures.append(f"xhap {' '.join(full)}: simulates the dataset first")
                continue
            took = time.monotonic() - t0
            if code != 2 or needle not in err or took > 30:
                failures.append(f"xhap {' '.join(full)} -> exit {code} in {took:.0f} s: "
                                f"{err.strip()!r}")
    assert not failures, "\n".join(failures)
