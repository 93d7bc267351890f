"""The built-in datasets: simulated sessions of either world, generated on first use and cached.

5 activities x ``repetitions`` sessions of ``duration_s`` each, from ``Config.seed``, in the
world ``data.world`` ("virtual": rendered forces, the paper's regime; "robot": a compliant
follower with a force sensor), each world cached separately. The cache
key covers the seed, the simulator parameters and the simulator version, so a change to any of
them regenerates; the same seed always gives identical traces.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..config import Config, DataConfig, rng_for
from ..io import cache_home, waiting_lock, write_json
from .formats import load_npz, save_npz
from .params import SimParams, sample_params
from .schema import Trace

SIMULATOR_VERSION = 1


def cache_root(data: DataConfig) -> Path:
    return Path(data.cache_dir) if data.cache_dir else cache_home()


def dataset_key(seed: int, data: DataConfig) -> str:
    """The cache key: seed, simulator parameters and version; the virtual world's also its
    world, device and rendering parameters (the robot world's key is unchanged)."""
    base = base_params(data.duration_s)
    spec = {"v": SIMULATOR_VERSION, "seed": seed, "params": base.to_dict()}
    if data.world != "robot":
        from .virtual import VIRTUAL_VERSION, render_params

        render = dataclasses.asdict(render_params(data.profile))
        if not render["viscous_nsm"]:          # added later: in the key only when set, so
            del render["viscous_nsm"]          # the caches of the built-in profiles stay valid
        spec.update(world=data.world, device=data.device, vv=VIRTUAL_VERSION,
                    profile=data.profile, render=render)
    blob = json.dumps(spec, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def base_params(duration_s: float) -> SimParams:
    """Simulator parameters for a session of ``duration_s``: 10 s activation and shutdown
    phases for the standard 120 s, scaled down for short sessions."""
    start = min(10.0, 0.1 * duration_s)
    stop = duration_s - start
    return dataclasses.replace(SimParams(), duration_s=duration_s, start_s=start, stop_s=stop)


def _one(args, channel=None) -> Trace:
    """One simulated session: (activity, repetition, seed, duration_s[, world, device,
    profile]); ``channel``: the link between the two sides (:mod:`xhap.loop`; None: the
    perfect link the built-in sessions are simulated over)."""
    activity, rep, seed, duration, *rest = args
    world, device, profile = (rest + ["robot", "omni", "stiff-contact"][len(rest):])[:3]
    params = sample_params(rng_for(seed, "params", activity, rep), base_params(duration))
    if world == "virtual":
        from .virtual import simulate_virtual

        return simulate_virtual(activity, rep, seed, params, device, profile, channel=channel)
    from .simulator import simulate

    return simulate(activity, rep, seed, params, channel=channel)


def session_name(activity: str, rep: int) -> str:
    return f"{activity}_rep{rep}.npz"


def generate(out: str | Path, activities, repetitions: int, seed: int,
             duration_s: float = 120.0, workers: int | None = None, world: str = "robot",
             device: str = "omni", profile: str = "stiff-contact") -> list[Path]:
    """Simulate every (activity, repetition) of ``world`` into ``out`` as NPZ, in parallel."""
    out = Path(out)
    jobs = [(a, r, seed, duration_s, world, device, profile) for a in activities
            for r in range(repetitions)]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    paths = []
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            traces = list(pool.map(_one, jobs))
    else:
        traces = [_one(j) for j in jobs]
    for (a, r, *_), tr in zip(jobs, traces):
        paths.append(save_npz(tr, out / session_name(a, r)))
    return paths


def default_dataset(cfg: Config | None = None, progress=None) -> list[Trace]:
    """All sessions of the default dataset (untrimmed), from the cache or freshly simulated."""
    cfg = cfg or Config()
    d = cfg.data
    prefix = "dataset" if d.world == "robot" else f"dataset-{d.world}"
    root = cache_root(d) / f"{prefix}-{dataset_key(cfg.seed, d)}"
    want = [(a, r) for a in d.activities for r in range(d.repetitions)]
    with waiting_lock(root.parent / f".{root.name}.lock"):   # one process fills it
        return _fill(root, want, cfg, progress)


def _fill(root: Path, want, cfg: Config, progress) -> list[Trace]:
    d = cfg.data
    index = _read_index(root)
    n_index = dict(index)
    status = {(a, r): _check(root / session_name(a, r), index) for a, r in want}
    bad = [root / session_name(*k) for k, v in status.items() if v == "bad"]
    if bad:
        from ..errors import warn

        warn(f"{len(bad)} cached session(s) truncated or replaced (e.g. {bad[0]}); "
             f"simulating them again")
    missing = [k for k, v in status.items() if v in ("missing", "bad")]
    if missing:
        if progress:
            progress(f"simulating {len(missing)} sessions into {root}")
        acts = sorted({a for a, _ in missing})
        generate(root, acts, d.repetitions, cfg.seed, d.duration_s, world=d.world,
                 device=d.device, profile=d.profile)
        for a in acts:
            for r in range(d.repetitions):
                index[session_name(a, r)] = _stamp(root / session_name(a, r))
    if index != n_index:
        write_json(root / INDEX, index)
    return [load_npz(root / session_name(a, r)) for a, r in want]


INDEX = "index.json"    # each cached session's size, mtime and sha256, written after it


def _read_index(root: Path) -> dict:
    try:
        ix = json.loads((root / INDEX).read_text())
        return ix if isinstance(ix, dict) else {}
    except (OSError, ValueError):
        return {}


def _stamp(path: Path) -> dict:
    st = path.stat()
    return {"bytes": st.st_size, "mtime_ns": st.st_mtime_ns,
            "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def _check(path: Path, index: dict) -> str:
    """"ok", "missing" or "bad": a cached session is the one this cache wrote if its size and
    mtime are as recorded (else its sha256). A file of a cache written before the index
    existed is read once and, if whole, recorded (``index`` is updated in place)."""
    if not path.exists():
        return "missing"
    rec = index.get(path.name)
    if isinstance(rec, dict):
        st = path.stat()
        if rec.get("bytes") == st.st_size and rec.get("mtime_ns") == st.st_mtime_ns:
            return "ok"
        return "ok" if rec.get("sha256") == _stamp(path)["sha256"] else "bad"
    try:
        load_npz(path)
    except Exception:                  # any unreadable file is simply simulated again
        return "bad"
    index[path.name] = _stamp(path)
    return "ok"
