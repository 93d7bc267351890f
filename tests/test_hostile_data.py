"""Hostile recordings and weights: a finite but absurd value is refused at load (one error line
naming file, line and column; exit 2; nothing written), the dataset fingerprint sees any edit,
non-finite fitted parameters are never written or loaded, and names with control characters
cannot split the text output."""

import subprocess
import sys

import numpy as np
import pytest

from xhap.traces import formats
from xhap.traces.bounds import Bounds
from xhap.traces.loaders import load_any
from xhap.traces.tables import TraceFileError

KIN_HEADER = ["Timestamp", "PositionX", "PositionY", "PositionZ", "VelocityX", "VelocityY",
              "VelocityZ", "ForceX", "ForceY", "ForceZ", "PacketRate"]


@pytest.fixture(scope="module")
def trace():
    from xhap.traces.dataset import _one

    return _one(("rb_inter", 0, 5, 15.0)).slice(0, 4000)


def _write_side(path, t_us, pos, vel, force):
    rows = [",".join(KIN_HEADER)]
    for i in range(len(t_us)):
        rows.append(",".join([f"{t_us[i]:.0f}"] + [f"{v:.9g}" for v in (*pos[i], *vel[i],
                                                                         *force[i])] + ["1000"]))
    path.write_text("\n".join(rows) + "\n")


def _pair(folder, tr, edit=None):
    """A Kinaesthetic pair of ``tr`` in ``folder``; ``edit(side, arrays)`` changes one side."""
    folder.mkdir(parents=True, exist_ok=True)
    t = 1.7e15 + np.arange(len(tr)) * 1000.0
    sides = {"Client": [t, tr.pos.copy(), tr.vel.copy(), np.zeros_like(tr.force)],
             "Server": [t.copy(), tr.pos.copy(), tr.vel.copy(), tr.force.copy()]}
    if edit:
        edit(sides)
    for side, arrays in sides.items():
        _write_side(folder / f"Task{side}.csv", *arrays)
    return folder


def xhap(*argv, cwd=None):
    return subprocess.run([sys.executable, "-m", "xhap", *map(str, argv)], capture_output=True,
                          text=True, cwd=cwd)


def _one_error_line(r, *needles):
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("xhap: error:"), r.stderr
    assert "Traceback" not in r.stderr and "Warning" not in r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _poison_force(sides):
    sides["Server"][3][1234, 0] = 1e308          # row 1234: line 1236 (header is line 1)


def test_absurd_force_refused_by_every_command_that_loads_it(trace, tmp_path):
    """The case of a 1e308 N sample in a Kinaesthetic Server file: data index, data inspect and
    train refuse it naming the file, the line and the column; train writes nothing."""
    root = tmp_path / "data"
    _pair(root / "rb_inter", trace, _poison_force)
    server = root / "rb_inter" / "TaskServer.csv"
    for argv in (("data", "index", root), ("data", "inspect", server)):
        _one_error_line(xhap(*argv), f"{server}:1236", "'ForceX'", "1e+308", "data.max_force_n")
    out = tmp_path / "runs"
    _one_error_line(xhap("train", "--data", root, "--model", "ridge", "--out", out),
                    f"{server}:1236")
    assert not out.exists()


def test_absurd_position_and_time_refused_before_alignment(trace, tmp_path):
    def pos(sides):
        sides["Client"][1][10, 2] = -1e308

    def last_time(sides):
        sides["Client"][0][-1] = 1e300                # increasing, but 1e294 s long

    for name, edit, needles in (("p", pos, ("TaskClient.csv:12", "'PositionZ'", "2 m")),
                                ("t", last_time, ("TaskClient.csv", "data.max_duration_s"))):
        folder = _pair(tmp_path / name, trace, edit)
        with pytest.raises(TraceFileError) as e:
            load_any(folder)
        for n in needles:
            assert n in str(e.value)


def test_bounds_are_configurable_and_follow_the_declared_units(trace, tmp_path):
    tr = trace.slice(0)
    tr.force = trace.force.copy()
    tr.force[100] = (0.0, 150.0, 0.0)                  # beyond the default 100 N
    p = formats.save_npz(tr, tmp_path / "s.npz")
    with pytest.raises(TraceFileError, match=r"s.npz: row 100: column force_y: 150 is beyond"):
        load_any(p)
    assert load_any(p, bounds=Bounds(force_n=200.0)).force[100, 1] == 150.0
    cfg = tmp_path / "c.toml"
    cfg.write_text("[data]\nmax_force_n = 200.0\n")
    assert xhap("data", "inspect", p).returncode == 2
    assert xhap("data", "inspect", p, "--config", cfg).returncode == 0
    # stored in mN: 150 N is 150000 mN, refused against the same SI bound; 50 N passes
    from xhap.datasets.entry import Entry
    from xhap.datasets.prepared import load_entry

    e = Entry(p, (p,), "xhap-npz", "rb_inter", 0, units={"pos": "m", "vel": "m/s",
                                                         "force": "mN"})
    tr.force[100] = (0.0, 150_000.0, 0.0)              # 150 N in mN
    formats.save_npz(tr, p)
    with pytest.raises(TraceFileError, match="in the file's units"):
        load_entry(e, 1000.0, tmp_path / "cache")
    tr.force[100] = (0.0, 50_000.0, 0.0)               # 50 N in mN
    formats.save_npz(tr, p)
    got, _ = load_entry(e, 1000.0, tmp_path / "cache")
    assert got.force[100, 1] == pytest.approx(50.0)


def test_fingerprint_sees_any_single_edit(trace):
    """Every sample of every array counts (it hashed every 97th force sample): an edit of one
    force sample at an index that is no multiple of 97, of one position, of one timestamp."""
    from xhap.windows import fingerprint

    base = fingerprint([trace])
    for name, idx in (("force", (1000, 1)), ("pos", (5, 0)), ("vel", (3999, 2)), ("t", (7,))):
        tr = trace.slice(0)
        a = getattr(tr, name).copy()
        a[idx] += 1e-3
        setattr(tr, name, a)
        assert fingerprint([tr]) != base, name
    assert fingerprint([trace.slice(0)]) == base


def test_nonfinite_parameters_never_written_or_loaded(tmp_path):
    """weights.save refuses NaN / huge parameters and writes nothing; a weights file that holds
    them (written behind its back) is refused by every command that opens it."""
    import torch
    from safetensors.torch import save_file

    from xhap.errors import XhapError
    from xhap.estimators import get, load
    from xhap.estimators import weights as W

    for bad in (np.nan, np.inf, 1e20):
        with pytest.raises(XhapError, match="nothing written"):
            W.save(tmp_path / "x.safetensors", {"w": np.array([1.0, bad], np.float32)},
                   {"model": "ridge"})
        assert not list(tmp_path.iterdir())
    ridge = load("ridge")
    good = get("ridge").save(ridge, tmp_path / "w" / "ridge.safetensors", {**ridge.manifest})
    tensors, _ = W.read(good)
    tensors = {k: v.clone() for k, v in tensors.items()}
    first = next(iter(tensors))
    tensors[first].view(-1)[0] = float("nan")
    save_file(tensors, str(good))                       # a valid file around a NaN
    import hashlib
    import json

    man = json.loads(good.with_suffix(".json").read_text())
    man["sha256"] = hashlib.sha256(good.read_bytes()).hexdigest()
    good.with_suffix(".json").write_text(json.dumps(man))
    with pytest.raises(XhapError, match="refusing to load it"):
        W.read(good)
    out = tmp_path / "bundle"
    out.mkdir()
    _one_error_line(xhap("export", "--model", "ridge", "--weights", good, "--format", "c",
                         "--out", out), "not finite")
    assert not list(out.iterdir())
    assert torch.isnan(tensors[first]).any()


def test_interrupted_training_without_checkpoint_has_one_story(tmp_path):
    """A training killed before its first checkpoint: --resume says there is nothing to resume
    and why, and a run without --resume starts over (does not claim --resume would work)."""
    from xhap.errors import XhapError
    from xhap.training.workflow import check_out

    (tmp_path / "tcn.partial").mkdir()
    with pytest.raises(XhapError, match="holds no checkpoint.*without --resume"):
        check_out(tmp_path, ["tcn"], resume=True)
    assert check_out(tmp_path, ["tcn"]) == tmp_path
    (tmp_path / "tcn.partial" / "last.safetensors").write_bytes(b"x")
    with pytest.raises(XhapError, match="--resume continues it"):
        check_out(tmp_path, ["tcn"])


def test_control_characters_in_names_are_escaped(trace, tmp_path):
    """A newline in a file name neither splits the index table nor is read as a repetition."""
    from xhap.datasets.discover import split_name

    assert split_name("push_rep2\n") == ("push_rep2\n", None)
    assert split_name("push_rep2") == ("push", 2)
    root = tmp_path / "data" / "rb_inter"
    root.mkdir(parents=True)
    for r in range(3):
        formats.save_npz(trace, root / f"s{r}\nx.npz")
    res = xhap("data", "index", tmp_path / "data")
    assert res.returncode == 0, res.stderr
    rows = [ln for ln in res.stdout.splitlines() if ln.startswith("rb_inter/")]
    assert len(rows) == 3 and all("\\n" in ln for ln in rows)
    bad = tmp_path / "a\nb.npz"
    bad.write_bytes(b"not a zip")
    _one_error_line(xhap("data", "inspect", bad), "a\\nb.npz")


def test_weights_files_get_ordinary_permissions_and_messages_plain_numbers(tmp_path):
    """The tensors' file gets the manifest's permissions (safetensors recreates the temporary
    file, which mkstemp made 0600), and an error message prints numbers, not numpy reprs."""
    import os

    from xhap.estimators import weights as W
    from xhap.traces.loaders import load_tum

    W.save(tmp_path / "w.safetensors", {"a": np.zeros(3, np.float32)}, {"model": "ridge"})
    umask = os.umask(0)
    os.umask(umask)
    for name in ("w.safetensors", "w.json"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~umask, name
    head = "time,MP_x,MP_y,MP_z,MV_x,MV_y,MV_z,SF_x,SF_y,SF_z\n"
    rows = [f"{i * 0.001:.3f},0,0,0,0,0,0,0,0,0\n" for i in range(10)]
    p = tmp_path / "dup.csv"
    p.write_text(head + "".join(rows[:5] + [rows[4]] + rows[5:]))
    with pytest.raises(TraceFileError) as e:
        load_tum(p)
    assert "timestamp 0.004 after 0.004" in str(e.value) and "np." not in str(e.value)
