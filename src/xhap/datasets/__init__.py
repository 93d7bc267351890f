"""Datasets: the built-in simulated one, or the user's recordings (a folder or a manifest).

    from xhap.datasets import open_dataset
    ds = open_dataset(cfg)                    # cfg.data.source: "" = built-in, else a PATH
    ds.split.train, ds.split.val, ds.split.test
    ds.index()                                # what `xhap data index` prints

A folder is read by the convention of :mod:`.discover`; a ``dataset.toml`` (the PATH itself,
or at the folder's root) lists sessions by hand (:mod:`.manifest`). Sessions load through the
trace loaders, are converted to SI units and cached (:mod:`.prepared`), trimmed, and split by
into train / select / test by repetition, or by time where there are too few sessions
(:mod:`.split`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from ..config import Config
from ..errors import XhapError
from ..traces.bounds import Bounds
from ..traces.schema import Trace
from ..windows import Split, fingerprint, prepare
from .discover import discover
from .entry import Entry
from .manifest import read_manifest
from .prepared import load_entry
from .provenance import provenance
from .split import split_sessions

BUILTIN = "built-in"


@dataclass
class Dataset:
    name: str
    root: Path | None                      # None: the built-in simulated dataset
    entries: list[Entry]
    traces: list[Trace]                    # prepared, untrimmed, in entry order
    split: Split
    skipped: list[Path] = field(default_factory=list)
    cached: int = 0                        # sessions read from the prepared-array cache

    @cached_property
    def fingerprint(self) -> str:
        """What weights trained on this split saw (training and selection sessions)."""
        return fingerprint(self.split.train + self.split.val)

    @property
    def activities(self) -> list[str]:
        return list(dict.fromkeys(e.activity for e in self.entries))

    def describe(self) -> str:
        """One line naming the dataset for reports and warnings."""
        n = len(self.entries)
        where = "simulated, docs/data.md" if self.root is None else str(self.root)
        return (f"{self.name} ({where}; {n} session{'s' * (n != 1)}, "
                f"{len(self.activities)} activities; fingerprint {self.fingerprint})")

    def _rel(self, p: Path) -> str:
        if self.root is None:
            return str(p)
        base = self.root if self.root.is_dir() else self.root.parent
        try:
            return str(p.resolve().relative_to(base.resolve()))
        except ValueError:
            return str(p)

    def _names(self, part: list[Trace]) -> list[str]:
        """The sessions behind the (trimmed, possibly time-cut) traces of one split part."""
        return [self._rel(self.entries[t.meta["session_index"]].path) for t in part]

    def index(self) -> dict:
        """The JSON of ``xhap data index``: sessions, activities, splits (paths relative to
        the dataset root)."""
        rows = []
        for e, tr in zip(self.entries, self.traces):
            rows.append({"path": self._rel(e.path), "activity": e.activity,
                         "repetition": e.repetition, "format": e.format, "samples": len(tr),
                         "rate_hz": tr.rate_hz, "duration_s": tr.duration_s,
                         "clock_offset_s": tr.meta.get("clock_offset_s")})
        s = self.split
        return {"name": self.name, "fingerprint": self.fingerprint, "sessions": rows,
                "activities": self.activities,
                "splits": {"train": self._names(s.train), "val": self._names(s.val),
                           "test": self._names(s.test)},
                "split_by": dict(s.how), "val_is_test": s.val_is_test,
                "skipped": [self._rel(p) for p in self.skipped]}


def _builtin(cfg: Config, progress=None) -> Dataset:
    from ..traces.dataset import default_dataset, session_name

    d = cfg.data
    traces = default_dataset(cfg, progress)
    for i, t in enumerate(traces):
        t.meta["session_index"] = i
    split = prepare(traces, d.trim_head, d.trim_tail, d.val_repetitions, d.test_repetitions)
    split.how = {a: "repetition" for a in d.activities}
    reps = [int(t.meta.get("repetition", 0)) for t in traces]
    entries = [Entry(Path(session_name(t.activity, r)), (), "simulated", t.activity, r)
               for t, r in zip(traces, reps)]
    return Dataset(f"{BUILTIN} ({d.world} world)", None, entries, traces, split)


def _trim(tr: Trace, e: Entry, window: int) -> Trace:
    head = int(round(e.trim_head_s * tr.rate_hz))
    tail = int(round(e.trim_tail_s * tr.rate_hz))
    if head + tail + window + 1 >= len(tr):
        raise XhapError(f"{e.path}: {len(tr)} samples, shorter than its trims ({head} + {tail} "
                        f"samples) plus a {window}-sample window")
    return tr.trimmed(head, tail)


def open_dataset(cfg: Config, source: str | Path | None = None, progress=None) -> Dataset:
    """The dataset ``source`` (default ``cfg.data.source``; empty: the built-in one)."""
    src = str(source if source is not None else cfg.data.source)
    if not src:
        return _builtin(cfg, progress)
    d = cfg.data
    path = Path(src).expanduser()
    if not path.exists():
        raise XhapError(f"{path}: no such dataset folder or manifest")
    skipped: list[Path] = []
    if path.is_file() and path.suffix == ".toml":
        name, entries = read_manifest(path)
    elif path.is_dir() and (path / "dataset.toml").exists():
        name, entries = read_manifest(path / "dataset.toml")
    elif path.is_dir():
        entries, skipped = discover(path)
        name = path.resolve().name
    else:
        raise XhapError(f"{path}: a dataset is a folder or a dataset.toml manifest")
    entries = [e if (e.trim_head_s or e.trim_tail_s) else dataclasses.replace(
        e, trim_head_s=d.source_trim_head_s, trim_tail_s=d.source_trim_tail_s) for e in entries]
    traces, sessions, cached = [], [], 0
    if progress:
        progress(f"loading {len(entries)} sessions from {path}")
    for i, e in enumerate(entries):
        tr, hit = load_entry(e, d.rate_hz, Path(d.cache_dir) if d.cache_dir else None,
                             bounds=Bounds.of(d))
        cached += hit
        tr.meta.update({"activity": e.activity, "repetition": e.repetition, "session_index": i})
        traces.append(tr)
        sessions.append((_trim(tr, e, d.window), e.activity, e.repetition, str(e.path)))
    split = split_sessions(sessions, d.val_repetitions, d.window, d.time_split_fraction,
                           d.test_repetitions)
    return Dataset(name, path, entries, traces, split, skipped, cached)


__all__ = ["Dataset", "Entry", "open_dataset", "discover", "read_manifest", "provenance",
           "BUILTIN"]
