"""``dataset.toml``: sessions listed by hand, for layouts the folder convention does not fit.

    [dataset]                      # optional
    name = "omni-lab-2026"
    trim_head_s = 1.0              # defaults for every session below
    trim_tail_s = 1.0

    [[session]]
    path = "day1/pushClient.csv"   # relative to the manifest (a Kinaesthetic pair: either half)
    activity = "dyn_push"
    repetition = 0
    trim_head_s = 2.0              # optional, overrides the default
    units = {pos = "mm", vel = "mm/s", force = "N"}     # optional, converted to SI
    axes = ["x", "-z", "y"]        # optional: output axis i = signed input axis

Every key is checked; an unknown key, a wrong type or a path that does not exist is one error
naming the manifest and the entry.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from ..errors import XhapError
from .discover import _kind
from .entry import AXES, Entry, check_axes, check_units

SESSION_KEYS = {"path", "activity", "repetition", "trim_head_s", "trim_tail_s", "units", "axes"}
DATASET_KEYS = {"name", "trim_head_s", "trim_tail_s", "units", "axes"}


def _seconds(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
        raise XhapError(f"{where}: must be a non-negative number of seconds, got {v!r}")
    return float(v)


def read_manifest(path: Path) -> tuple[str, list[Entry]]:
    """(dataset name, entries) of a ``dataset.toml``."""
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise XhapError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise XhapError(f"{path}: invalid TOML: {exc}") from None
    extra = set(raw) - {"dataset", "session"}
    if extra:
        raise XhapError(f"{path}: unknown table(s) {', '.join(sorted(extra))} "
                        f"(known: dataset, session)")
    head = raw.get("dataset", {})
    if not isinstance(head, dict) or set(head) - DATASET_KEYS:
        raise XhapError(f"{path}: [dataset] keys must be among {', '.join(sorted(DATASET_KEYS))}")
    sessions = raw.get("session", [])
    if not isinstance(sessions, list) or not sessions:
        raise XhapError(f"{path}: no [[session]] entries")
    entries = []
    for i, s in enumerate(sessions):
        where = f"{path}: session {i + 1}"
        if not isinstance(s, dict):
            raise XhapError(f"{where}: must be a table")
        unknown = set(s) - SESSION_KEYS
        if unknown:
            raise XhapError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} "
                            f"(known: {', '.join(sorted(SESSION_KEYS))})")
        for k in ("path", "activity"):
            if not isinstance(s.get(k), str) or not s[k]:
                raise XhapError(f"{where}: '{k}' must be a non-empty string")
        rep = s.get("repetition", i)
        if isinstance(rep, bool) or not isinstance(rep, int) or rep < 0:
            raise XhapError(f"{where}: 'repetition' must be a non-negative integer")
        p = (path.parent / s["path"]).resolve()
        if not p.exists():
            raise XhapError(f"{where}: {p}: no such file or folder")
        kind = _kind(p) if p.is_file() else "kinaesthetic"
        if kind is None:
            raise XhapError(f"{where}: {p}: not a recognised trace file")
        files = (p,)
        if kind == "kinaesthetic":
            from ..traces.loaders import kinaesthetic_pair

            files = kinaesthetic_pair(p)
        units = check_units({**head.get("units", {}), **s.get("units", {})}, where)
        axes = check_axes(s.get("axes", head.get("axes", AXES)), where)
        entries.append(Entry(files[0], tuple(files), kind, s["activity"], rep,
                             _seconds(s.get("trim_head_s", head.get("trim_head_s", 0.0)),
                                      f"{where}: trim_head_s"),
                             _seconds(s.get("trim_tail_s", head.get("trim_tail_s", 0.0)),
                                      f"{where}: trim_tail_s"), units, axes))
    seen = {}
    for e in entries:
        key = (e.activity, e.repetition)
        if key in seen:
            raise XhapError(f"{path}: sessions {seen[key]} and {e.path} are both "
                            f"{e.activity} repetition {e.repetition}")
        seen[key] = e.path
    return str(head.get("name", path.parent.name)), entries
