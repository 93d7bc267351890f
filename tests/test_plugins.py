"""Components from another installed package: a throwaway plugin package (a module and its
dist-info with entry points, on the path of a fresh interpreter, as pip installs one) adds a
receiver and a loss model with a parameter of its own; the commands list, score and run them
with no edit to xhap; a broken entry point is one warning line and the rest still load."""

import json
import os
import subprocess
import sys

import pytest

PLUGIN = '''
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from xhap.api import Experiment, LossModel, Receiver, Table


class Half(Receiver):
    """Half the last force."""

    def predict(self, force, operator):
        return 0.5 * force[:, -1, :]


class EveryTenth(LossModel):
    snr_driven = False

    def __init__(self, offset: int = 0):
        self.offset = offset

    def lost_steps(self, steps, seed, stream, snr_db=None):
        return np.arange(self.offset, steps, 10, dtype=np.int64)


@dataclass(frozen=True)
class Count:
    key: ClassVar[str] = "plugin_count"
    title: ClassVar[str] = "Sessions"
    sessions: int = 0

    def to_json(self):
        return {"sessions": self.sessions}

    def table(self):
        return Table("plugin_count", ("sessions",), ((self.sessions,),))

    def figures(self, out):
        return []

    def section(self, ctx):
        return f"<h2>{self.title}</h2><p>{self.sessions} sessions reported</p>"


def _run(rt, executor=None, done=None):
    return Count(len(rt.reported))


COUNT = Experiment("plugin-count", "plugin_count", "count the reported sessions", _run)
'''

ENTRY_POINTS = '''[xhap.receivers]
half = xhap_demo_plugin:Half
broken = xhap_demo_plugin_missing:Nothing

[xhap.loss_models]
every-tenth = xhap_demo_plugin:EveryTenth

[xhap.experiments]
plugin-count = xhap_demo_plugin:COUNT
'''


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    d = tmp_path_factory.mktemp("site")
    (d / "xhap_demo_plugin").mkdir()
    (d / "xhap_demo_plugin" / "__init__.py").write_text(PLUGIN)
    info = d / "xhap_demo_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: xhap-demo-plugin\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    return d


def _xhap(site, *args):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}
    return subprocess.run([sys.executable, "-m", "xhap", *args], capture_output=True,
                          text=True, env=env, timeout=600)


def test_a_plugin_receiver_is_listed_and_scored(site):
    r = _xhap(site, "models", "--json")
    assert r.returncode == 0, r.stderr
    models = {m["name"]: m for m in json.loads(r.stdout)}
    assert models["half"]["kind"] == "fixed" and "zoh" in models
    assert "broken" not in models
    warns = [ln for ln in r.stderr.splitlines() if "broken" in ln]
    assert len(warns) == 1 and "could not be loaded" in warns[0] and "left out" in warns[0]
    r = _xhap(site, "evaluate", "--models", "half,zoh", "--stride", "200",
              "--horizon-stride", "0", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["models"]
    # half the last force restores less than the hold, which is its own estimate doubled
    assert set(rows) == {"half", "zoh"} and rows["half"]["mse"] > rows["zoh"]["mse"] > 0


def test_a_plugin_loss_model_takes_its_own_table(site, tmp_path):
    conf = tmp_path / "c.toml"
    conf.write_text('[link.loss]\nmodel = "every-tenth"\n[link.loss.every-tenth]\noffset = 3\n')
    r = _xhap(site, "link", "plr", "--steps", "100000", "--json", "--config", str(conf))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["plr"] == 0.1 and out["lost"] == 10_000 and out["snr_driven"] is False
    conf.write_text('[link.loss]\nmodel = "every-tenth"\n[link.loss.every-tenth]\nofset = 3\n')
    r = _xhap(site, "link", "plr", "--steps", "100", "--json", "--config", str(conf))
    assert r.returncode == 2 and "link.loss.every-tenth.ofset" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    conf.write_text('[link.loss]\nmodel = "every-tenth"\n[link.loss.every-tenth]\n'
                    'offset = "x"\n')
    r = _xhap(site, "link", "plr", "--steps", "100", "--json", "--config", str(conf))
    assert r.returncode == 2 and "expected an integer" in r.stderr


def test_a_plugin_experiment_runs_like_the_built_in_ones(site, tmp_path):
    out = tmp_path / "out"
    r = _xhap(site, "experiment", "plugin-count", "--out", str(out), "--quick")
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "results.json").read_text())["plugin_count"] == {"sessions": 5}
    assert (out / "plugin_count.csv").read_text().splitlines() == ["sessions", "5"]
    assert "5 sessions reported" in (out / "report.html").read_text()
