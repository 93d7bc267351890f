"""Load a session once, in SI units on a uniform grid, and cache the prepared arrays.

The cache key is every file's resolved path, size and modification time, the loader settings
(rate, clock alignment, units, axes) and :data:`LOADER_VERSION`; a hit reads one compressed
NPZ, so a second run over a 300 MB dataset starts in seconds. Trims are applied after the
cache (they do not change the prepared arrays).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from ..errors import warn
from ..io import cache_home, stamp_ok, write_stamp
from ..traces.bounds import DEFAULT, Bounds
from ..traces.formats import load_csv, load_npz, save_npz
from ..traces.loaders import load_kinaesthetic, load_tum
from ..traces.schema import Trace
from ..traces.tables import TraceFileError
from .entry import UNITS, Entry, remap

LOADER_VERSION = 3          # 3: arrays checked against physical bounds (traces.bounds)


def cache_key(e: Entry, rate_hz: float, bounds: Bounds = DEFAULT) -> str:
    files = []
    for f in e.files:
        st = f.stat()
        files.append([str(f.resolve()), st.st_size, st.st_mtime_ns])
    blob = json.dumps({"v": LOADER_VERSION, "files": files, "rate_hz": rate_hz,
                       "bounds": dataclasses.asdict(bounds), **e.options()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def _read(e: Entry, rate_hz: float, bounds: Bounds) -> Trace:
    """The session as stored, checked against ``bounds`` in the entry's own units."""
    b = bounds.in_units({q: UNITS[q][u] for q, u in e.units.items()})
    if e.format == "kinaesthetic":
        return load_kinaesthetic(e.path, rate_hz, bounds=b)
    if e.format == "tum":
        return load_tum(e.path, rate_hz, b)
    if e.format == "xhap-npz":
        return load_npz(e.path, b)
    return load_csv(e.path, rate_hz, b)


def _convert(tr: Trace, e: Entry) -> Trace:
    pos = remap(tr.pos * UNITS["pos"][e.units["pos"]], e.axes)
    vel = remap(tr.vel * UNITS["vel"][e.units["vel"]], e.axes)
    force = remap(tr.force * UNITS["force"][e.units["force"]], e.axes)
    return Trace(tr.t, pos, vel, force, dict(tr.meta), tr.contact)


def load_entry(e: Entry, rate_hz: float, cache_dir: Path | None = None,
               tolerance: float = 0.01, bounds: Bounds = DEFAULT) -> tuple[Trace, bool]:
    """(the prepared session, whether it came from the cache). The session must be sampled at
    ``rate_hz`` (within ``tolerance``); a Kinaesthetic pair is resampled onto that grid. Its
    arrays are checked against ``bounds`` (SI; :mod:`xhap.traces.bounds`)."""
    root = (cache_dir or cache_home()) / "prepared"
    path = root / f"{cache_key(e, rate_hz, bounds)}.npz"
    if path.exists():
        # the entry this cache wrote, byte for byte; one from before the stamps is read once
        # and stamped if whole
        unstamped = not path.with_name(path.name + ".sha256").exists()
        if unstamped or stamp_ok(path):
            try:
                tr = load_npz(path, bounds)
                if unstamped:
                    write_stamp(path)
                return tr, True
            except TraceFileError:
                pass
        warn(f"{path}: prepared-session cache entry is damaged or replaced; rebuilding it "
             f"from {e.path}")
    tr = _convert(_read(e, rate_hz, bounds), e)
    if abs(tr.rate_hz - rate_hz) > tolerance * rate_hz:
        raise TraceFileError(f"{e.path}: sampled at {tr.rate_hz:.1f} Hz, the dataset at "
                             f"{rate_hz:g} Hz (sessions at different rates)")
    tr.meta.update({"format": e.format, "source_path": str(e.path)})
    save_npz(tr, path)
    write_stamp(path)
    return tr, False
