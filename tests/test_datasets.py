"""Own recordings: a dataset folder in two foreign formats (Kinaesthetic pairs with clock
offsets, TUM files) goes through data index, train, evaluate and reproduce, and the numbers are
computed on that data."""

import json
import subprocess
import sys

import numpy as np
import pytest

from xhap.cli.main import main
from xhap.config import Config
from xhap.datasets import open_dataset
from xhap.errors import ConfigError, XhapError
from xhap.traces.export import write_kinaesthetic, write_tum
from xhap.traces.schema import Trace

OFFSETS = {1: 2.5, 2: -1.25}


def _session(activity, rep, seconds=16):
    from xhap.traces.dataset import _one

    return _one((activity, rep, 3, seconds + 4.0)).slice(2000, 2000 + seconds * 1000)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("recordings")
    for r, off in OFFSETS.items():
        write_kinaesthetic(_session("dyn_push", r), root / "push", f"trial{r}", off, 2)
    for r in (1, 2):
        write_tum(_session("rb_tap", r), root / "tap" / f"tap_{r}.txt")
    write_tum(_session("rb_push_hold", 0), root / "hold" / "hold.csv")
    (root / "notes.txt").write_text("not a trace\n")
    return root


def _cli(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.slow
def test_index_finds_sessions_splits_and_offsets(dataset, capsys):
    rc, out, _ = _cli(capsys, "data", "index", str(dataset), "--json")
    assert rc == 0
    ix = json.loads(out)
    rows = {r["path"]: r for r in ix["sessions"]}
    assert set(rows) == {"push/trial1Client.csv", "push/trial2Client.csv", "tap/tap_1.txt",
                         "tap/tap_2.txt", "hold/hold.csv"}
    assert ix["activities"] == ["hold", "push", "tap"]
    for r in (1, 2):    # the offset found is within the robot's 2-sample following delay
        got = rows[f"push/trial{r}Client.csv"]
        assert got["clock_offset_s"] == pytest.approx(OFFSETS[r] + 0.001, abs=2.5e-3)
        assert got["repetition"] == r and got["format"] == "kinaesthetic"
        assert got["rate_hz"] == pytest.approx(1000.0)
    assert ix["splits"]["test"] == ["hold/hold.csv", "push/trial2Client.csv", "tap/tap_2.txt"]
    assert "push/trial1Client.csv" in ix["splits"]["train"]
    assert ix["split_by"] == {"hold": "time", "push": "repetition, selection by time",
                              "tap": "repetition, selection by time"}
    assert ix["skipped"] == ["notes.txt"] and ix["val_is_test"] is False


def _parts(split):
    """{session index: [(part, first t, last t), ...]} over the three parts of a split."""
    out = {}
    for part in ("train", "val", "test"):
        for t in getattr(split, part):
            out.setdefault(t.meta["session_index"], []).append((part, t.t[0], t.t[-1], t))
    return out


def _assert_no_leak(split, window):
    """No session in two parts unless cut by time, and then no window across a cut: the parts
    of one session are disjoint in time with at least ``window`` samples between them."""
    assert split.test is not split.val and not split.val_is_test
    for parts in _parts(split).values():
        parts.sort(key=lambda p: p[1])
        for (_, _, end, a), (_, start, _, _) in zip(parts, parts[1:]):
            dt = 1.0 / a.rate_hz
            assert start - end >= (window + 1) * dt - 1e-9     # >= a window of samples between
        if len(parts) > 1:
            assert len({p[0] for p in parts}) == len(parts)    # each cut piece in its own part


def test_split_by_time_keeps_a_window_gap(dataset):
    cfg = Config().replace(**{"data.source": str(dataset)})
    ds = open_dataset(cfg)
    _assert_no_leak(ds.split, cfg.data.window)
    hold = {p: next(t for t in getattr(ds.split, p) if t.activity == "hold")
            for p in ("train", "val", "test")}
    full = next(t for t in ds.traces if t.activity == "hold")
    start = int(np.flatnonzero(np.all(full.force == hold["test"].force[0], axis=1))[0])
    assert len(hold["train"]) + len(hold["val"]) + 2 * cfg.data.window <= start
    assert np.array_equal(full.force[: len(hold["train"])], hold["train"].force)
    assert len(hold["test"]) == pytest.approx(0.25 * len(full), abs=2)
    # the other activities: the last repetition is reported whole, selection is carved
    push_test = [t for t in ds.split.test if t.activity == "push"]
    assert len(push_test) == 1 and push_test[0].meta["repetition"] == 2


def test_builtin_split_is_three_way_by_repetition():
    from xhap.activities import ACTIVITIES
    from xhap.windows import prepare

    trs = []
    for i, (a, r) in enumerate((a, r) for a in ACTIVITIES[:2] for r in range(4)):
        n = 400
        t = np.arange(n) / 1000.0
        tr = Trace(t, np.zeros((n, 3)), np.zeros((n, 3)), np.full((n, 3), float(i)),
                   {"activity": a, "repetition": r, "session_index": i})
        trs.append(tr)
    sp = prepare(trs, 10, 10, (2,), (3,))
    assert [t.meta["repetition"] for t in sp.test] == [3, 3]
    assert [t.meta["repetition"] for t in sp.val] == [2, 2]
    assert sorted(t.meta["repetition"] for t in sp.train) == [0, 0, 1, 1]
    _assert_no_leak(sp, 20)
    ws = {p: {float(t.force[0, 0]) for t in getattr(sp, p)} for p in ("train", "val", "test")}
    assert not (ws["train"] & ws["val"]) and not (ws["val"] & ws["test"])
    with pytest.raises(XhapError, match="selection would see"):
        prepare(trs, 10, 10, (2,), (2,))
    with pytest.raises(ConfigError, match="also in data.val_repetitions"):
        Config().replace(**{"data.test_repetitions": [2]})


def test_second_load_comes_from_the_cache(dataset):
    cfg = Config().replace(**{"data.source": str(dataset)})
    first = open_dataset(cfg)
    again = open_dataset(cfg)
    assert again.cached == len(again.entries)
    for a, b in zip(first.traces, again.traces):
        assert np.array_equal(a.force, b.force) and np.array_equal(a.pos, b.pos)


@pytest.mark.slow
def test_train_then_evaluate_on_the_same_folder(dataset, tmp_path, capsys):
    w = tmp_path / "runs"
    rc, _, _ = _cli(capsys, "train", "--data", str(dataset), "--model", "ridge", "--out", str(w))
    assert rc == 0 and (w / "ridge.safetensors").exists()
    man = json.loads((w / "ridge.json").read_text())
    cfg = Config().replace(**{"data.source": str(dataset.resolve())})
    ds = open_dataset(cfg)
    assert man["dataset"] == ds.fingerprint and man["dataset_name"] == dataset.name
    assert man["splits"]["test"] == ds.index()["splits"]["test"]
    rc, out, err = _cli(capsys, "evaluate", "--data", str(dataset), "--weights-dir", str(w),
                        "--models", "ridge,zoh", "--json", "--latency-calls", "10",
                        "--horizon-stride", "200")
    assert rc == 0 and "warning" not in err            # trained on this very data
    got = json.loads(out)["models"]
    # the same numbers as a direct API call on that split
    from xhap.estimators import get
    from xhap.evaluation import evaluate, windows_of

    ref = evaluate(get("ridge").load(w / "ridge.safetensors"),
                   windows_of(ds.split.test, 20, stride=10))
    assert got["ridge"]["mse"] == pytest.approx(ref["mse"], rel=1e-9)
    assert set(got["ridge"]["per_activity"]) == {"hold", "push", "tap"}
    # zoh by hand: the targets t = 20 .. n-1 of each reported session in turn, every 10th of
    # them counted across sessions; the estimate f[t-1]; the MSE per activity, macro-averaged
    targets = [(tr, t) for tr in ds.split.test for t in range(20, len(tr))][::10]
    per = {}
    for tr, t in targets:
        f = tr.force.astype(np.float32).astype(np.float64)
        per.setdefault(tr.activity, []).append(((f[t - 1] - f[t]) ** 2).mean())
    assert sorted(per) == ["hold", "push", "tap"]
    for a, v in per.items():
        assert got["zoh"]["per_activity"][a]["mse"] == pytest.approx(np.mean(v), rel=1e-9)
    assert got["zoh"]["mse"] == pytest.approx(np.mean([np.mean(v) for v in per.values()]),
                                              rel=1e-9)
    # and not the default dataset's
    rc, out, _ = _cli(capsys, "evaluate", "--models", "zoh", "--json", "--latency-calls", "10",
                      "--horizon-stride", "0")
    assert json.loads(out)["models"]["zoh"]["mse"] != got["zoh"]["mse"]


def test_foreign_weights_warn_once_per_model(dataset, capsys):
    rc, _, err = _cli(capsys, "evaluate", "--data", str(dataset), "--models", "ridge,zoh",
                      "--latency-calls", "10", "--horizon-stride", "0")
    lines = [ln for ln in err.splitlines() if ln]
    assert rc == 0 and len(lines) == 1
    assert "ridge weights were trained on built-in" in lines[0]
    assert f"not on {dataset.name}" in lines[0]


@pytest.mark.slow
def test_train_all_with_a_budget_then_reproduce_quick(dataset, tmp_path):
    """The README workflow through the CLI: train --all with a budget, then reproduce --quick
    on the same data with those weights (a subprocess each, as a user runs them)."""
    w, out = tmp_path / "runs", tmp_path / "out"
    conf = tmp_path / "c.toml"
    conf.write_text('[experiments]\nestimators = ["xhap", "zoh", "ridge"]\n'
                    '[train]\nwindows_per_epoch = 2000\nval_windows = 1000\n')
    r = subprocess.run([sys.executable, "-m", "xhap", "train", "--data", str(dataset),
                        "--model", "xhap", "--budget-min", "0.05", "--out", str(w),
                        "--config", str(conf)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "xhap", "train", "--data", str(dataset),
                        "--model", "ridge", "--out", str(w)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads((w / "xhap.json").read_text())["train"]["budget_min"] == 0.05
    r = subprocess.run([sys.executable, "-m", "xhap", "reproduce", "--quick", "--data",
                        str(dataset), "--weights-dir", str(w), "--out", str(out),
                        "--config", str(conf)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    res = json.loads((out / "results.json").read_text())
    assert res["dataset"]["name"] == dataset.name and str(w) in res["weights"]
    assert set(res["model_table"]["table"]["zoh"]["per_activity"]) == {"hold", "push", "tap"}
    html = (out / "report.html").read_text()
    assert f"<b>Dataset:</b> {dataset.name}" in html and "hold: by time" in html


@pytest.mark.slow
def test_reproduce_quick_trains_first_without_weights(dataset, tmp_path):
    """Without --weights-dir every learned model is trained first, into OUT/weights (the path
    reproduce and experiment share; the model table alone, the whole report is the test
    above's)."""
    out = tmp_path / "out"
    conf = tmp_path / "c.toml"
    conf.write_text('[experiments]\nestimators = ["tcn", "zoh", "ridge"]\n'
                    'train_budget_min = 0.05\n'
                    '[train]\nwindows_per_epoch = 2000\nval_windows = 1000\n')
    r = subprocess.run([sys.executable, "-m", "xhap", "experiment", "models", "--data",
                        str(dataset), "--out", str(out), "--config", str(conf), "--quick"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (out / "weights" / "tcn.safetensors").exists()
    assert (out / "weights" / "ridge.safetensors").exists()
    res = json.loads((out / "results.json").read_text())
    assert "trained here on this dataset" in res["weights"] and not res["warnings"]


def _fails(argv, needle, tmp_path):
    out = tmp_path / "never"
    r = subprocess.run([sys.executable, "-m", "xhap", *argv, "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not out.exists()


@pytest.mark.slow
def test_bad_datasets_one_line_nothing_written(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "a.txt").write_text("hello\n")
    _fails(["train", "--model", "ridge", "--data", str(empty)], "no recognised session",
           tmp_path)
    half = tmp_path / "half" / "push"
    write_kinaesthetic(_session("dyn_push", 1, 4), half, "t1")
    (half / "t1Server.csv").unlink()
    _fails(["train", "--model", "ridge", "--data", str(half.parent)],
           "t1Client.csv: missing the other half", tmp_path)
    rates = tmp_path / "rates"
    tr = _session("rb_tap", 1, 4)
    write_tum(tr, rates / "tap" / "a_1.txt")
    import dataclasses

    slow = dataclasses.replace(tr, t=tr.t * 2)          # 500 Hz
    write_tum(slow, rates / "tap" / "a_2.csv", with_time=True)
    _fails(["train", "--model", "ridge", "--data", str(rates)], "a_2.csv", tmp_path)
    short = tmp_path / "short"
    write_tum(_session("rb_tap", 1, 4).slice(0, 15), short / "tap" / "x_1.txt")
    write_tum(_session("rb_tap", 2, 4), short / "tap" / "x_2.txt")
    _fails(["train", "--model", "ridge", "--data", str(short)], "x_1.txt: 15 samples",
           tmp_path)
    lone = tmp_path / "lone"
    write_tum(_session("rb_tap", 1, 4).slice(0, 60), lone / "tap" / "only.txt")
    _fails(["train", "--model", "ridge", "--data", str(lone)], "too short to split by time",
           tmp_path)
    man = tmp_path / "m" / "dataset.toml"
    man.parent.mkdir()
    man.write_text('[[session]]\npath = "gone.csv"\nactivity = "push"\n')
    _fails(["train", "--model", "ridge", "--data", str(man)], "gone.csv: no such file",
           tmp_path)
    _fails(["reproduce", "--quick", "--data", str(tmp_path / "nowhere")], "no such dataset",
           tmp_path)


def test_manifest_units_axes_and_trims(dataset, tmp_path):
    tr = _session("rb_tap", 1, 8)
    mm = dataclasses_replace(tr, pos=tr.pos * 1000.0, vel=tr.vel * 1000.0)
    write_tum(mm, tmp_path / "rec" / "a.txt")
    write_tum(mm, tmp_path / "rec" / "b.txt")
    (tmp_path / "rec" / "dataset.toml").write_text(
        '[dataset]\nname = "lab"\nunits = {pos = "mm", vel = "mm/s"}\n\n'
        '[[session]]\npath = "a.txt"\nactivity = "tap"\nrepetition = 0\naxes = ["y", "-x", "z"]\n'
        'trim_head_s = 1.0\n\n'
        '[[session]]\npath = "b.txt"\nactivity = "tap"\nrepetition = 1\n')
    ds = open_dataset(Config(), tmp_path / "rec")
    assert ds.name == "lab"
    a = ds.traces[0]
    assert np.allclose(a.pos[:, 0], tr.pos[:, 1], atol=1e-9)
    assert np.allclose(a.pos[:, 1], -tr.pos[:, 0], atol=1e-9)
    assert np.allclose(a.force[:, 1], -tr.force[:, 0], atol=1e-8)
    # 1 s trimmed at 1 kHz; the selection part carved from its end after a window's gap
    assert len(ds.split.train[0]) + 20 + len(ds.split.val[0]) == len(tr) - 1000
    assert ds.split.train[0].t[0] - a.t[0] == pytest.approx(1.0)


def dataclasses_replace(tr, **kw):
    import dataclasses

    return dataclasses.replace(tr, **kw)


def _shaped(kind, n=2000, activity="push"):
    """A session whose best receiver is known by construction on every target: ``"zigzag"``
    (0, 0.04, 0, 0.04, ... N: zero-order hold is off by 0.04 N <= 0.05 N, linear extrapolation
    by 0.08 N) or ``"ramp"`` (0.1 N per sample: linear extrapolation is exact, zero-order hold
    off by 0.1 N > 0.05 N)."""
    i = np.arange(n, dtype=float)
    f = 0.04 * (i % 2) if kind == "zigzag" else 0.1 * i
    return Trace(i / 1000.0, np.zeros((n, 3)), np.zeros((n, 3)), np.repeat(f[:, None], 3, 1),
                 {"activity": activity, "repetition": 1, "session_index": 0})


def test_model_best_follows_the_selection_split(dataset, monkeypatch):
    """--model best (and Restorer.best) pick what the selection split says, without looking
    at the reported split: a selection split of zigzags (zoh wins) reported on ramps (linear
    wins) chooses zoh, and the same two swapped choose linear."""
    import xhap.estimators
    from xhap.estimators import get
    from xhap.evaluation import select_best
    from xhap.realtime import Restorer

    ds = open_dataset(Config().replace(**{"data.source": str(dataset)}))
    names = ["linear", "zoh"]                  # linear first: a tie would pick it
    monkeypatch.setattr(xhap.estimators, "resolve",
                        lambda req, what="models": tuple(req or names))
    for val, test, want in (("zigzag", "ramp", "zoh"), ("ramp", "zigzag", "linear")):
        ds.split.val = [_shaped(val, activity=a) for a in ("hold", "push")]
        ds.split.test = [_shaped(test, activity=a) for a in ("hold", "push")]
        name, verdict = select_best(ds, world="robot", names=names)
        assert name == want and verdict["per_activity"] == {"hold": want, "push": want}
        chosen = Restorer.best(ds, world="robot").estimator
        assert type(chosen) is type(get(want).load(world="robot"))


@pytest.mark.slow
def test_train_on_the_executor_gives_the_serial_weights(dataset, tmp_path, capsys):
    """``train --workers 2`` (a process pool) writes the weights a serial run writes."""
    a, b = tmp_path / "serial", tmp_path / "pool"
    for out, extra in ((a, []), (b, ["--workers", "2"])):
        rc, _, _ = _cli(capsys, "train", "--data", str(dataset), "--model", "ridge",
                        "--out", str(out), *extra)
        assert rc == 0
    assert (a / "ridge.safetensors").read_bytes() == (b / "ridge.safetensors").read_bytes()


def test_evaluate_refuses_a_stride_that_leaves_a_handful_of_windows(dataset, capsys):
    rc, _, err = _cli(capsys, "evaluate", "--data", str(dataset), "--models", "zoh",
                      "--stride", "1e9")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "leaves" in err


def test_a_swapped_prepared_cache_entry_is_rebuilt(dataset, tmp_path, monkeypatch, capsys):
    import os

    monkeypatch.setenv("XHAP_CACHE", str(tmp_path))
    cfg = Config().replace(**{"data.source": str(dataset), "data.cache_dir": str(tmp_path)})
    first = open_dataset(cfg)
    a, b = sorted((tmp_path / "prepared").glob("*.npz"))[:2]
    swap = a.with_name("swap.tmp")
    swap.write_bytes(b.read_bytes())                  # another valid session in a's place
    os.replace(swap, a)
    capsys.readouterr()
    again = open_dataset(cfg)
    assert "rebuilding it" in capsys.readouterr().err
    for x, y in zip(first.traces, again.traces):
        assert np.array_equal(x.force, y.force)


@pytest.mark.slow
def test_evaluate_on_the_executor_gives_the_serial_numbers(dataset, tmp_path, capsys,
                                                           monkeypatch):
    """``evaluate --workers 2``: the receivers' parts (rows and bursts in chunks of whole
    inference batches, the last, partial batch in this process) scored in two one-thread
    processes give every number of a one-thread serial run bit for bit, and those of a serial
    run on every core to float rounding; ``--data`` twice gives one run per dataset, each the
    same."""
    import torch

    from xhap.experiments import scoring

    monkeypatch.setattr(scoring, "ROWS_PER_PART", 1000)     # rounded down to 512
    monkeypatch.setattr(scoring, "BURSTS_PER_PART", 512)
    one = tmp_path / "one-thread.toml"
    one.write_text("[compute]\nthreads = 1\n")
    base = ["evaluate", "--data", str(dataset), "--models", "xhap,ridge,kalman,linear",
            "--json", "--no-cache", "--latency-calls", "5", "--horizon-stride", "40"]
    threads = torch.get_num_threads()
    runs = []
    try:
        for extra in (["--config", str(one)], ["--config", str(one), "--workers", "2"],
                      ["--config", str(one), "--data", str(dataset), "--workers", "2"], []):
            torch.set_num_threads(threads)
            rc, out, _ = _cli(capsys, *base, *extra)
            assert rc == 0
            runs.append(json.loads(out))
    finally:
        torch.set_num_threads(threads)

    def scores(o):
        return {n: {k: v for k, v in m.items() if not k.startswith(("latency", "gpu"))}
                for n, m in o["models"].items()}

    serial, pool, both, every_core = runs
    assert scores(pool) == scores(serial) and pool["best"] == serial["best"]
    assert [r["dataset"] for r in both["runs"]] == [dataset.name] * 2
    assert all(scores(r) == scores(serial) for r in both["runs"])
    assert serial["models"]["xhap"]["horizon"]["windows"] > 512    # a burst part and a tail
    for n, m in scores(every_core).items():
        assert m["mse"] == pytest.approx(serial["models"][n]["mse"], rel=1e-6)
        assert m["horizon"]["mse"] == pytest.approx(serial["models"][n]["horizon"]["mse"],
                                                    rel=1e-5)
    # bursts an exact multiple of the batch (no partial batch), through the score cache
    monkeypatch.setenv("XHAP_CACHE", str(tmp_path / "cache"))
    exact = [*base[:4], "ridge,zoh", "--json", "--latency-calls", "5", "--horizon-stride",
             "70", "--config", str(one)]
    got = []
    for extra in (["--workers", "2"], []):
        torch.set_num_threads(threads)
        rc, out, _ = _cli(capsys, *exact, *extra)
        torch.set_num_threads(threads)
        assert rc == 0
        got.append(json.loads(out))
        assert len(list((tmp_path / "cache" / "scores").glob("*.json"))) == 4
    assert got[0]["models"]["ridge"]["horizon"]["windows"] % 512 == 0
    assert scores(got[0]) == scores(got[1])


def test_evaluate_refuses_several_datasets_and_several_worlds(dataset, capsys):
    for argv, msg in ((["--data", str(dataset), "--data", str(dataset), "--world",
                        "virtual,robot"], "several of one"),
                      (["--world", "mars"], "choose virtual or robot")):
        rc, _, err = _cli(capsys, "evaluate", "--models", "zoh", *argv)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and msg in err
    # one dataset with each world's shipped weights: the runs say which world
    rc, out, _ = _cli(capsys, "evaluate", "--data", str(dataset), "--world", "virtual,robot",
                      "--models", "zoh", "--json", "--horizon-stride", "0",
                      "--latency-calls", "5")
    assert rc == 0
    assert [(r["dataset"], r["world"]) for r in json.loads(out)["runs"]] == [
        (dataset.name, "virtual"), (dataset.name, "robot")]
