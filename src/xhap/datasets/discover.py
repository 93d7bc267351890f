"""Sessions of a dataset folder by the documented convention (docs/data.md):

* a session is a project NPZ / CSV file, a TUM-style MP/MV/SF file, or a Kinaesthetic pair
  (``NAMEClient.csv`` + ``NAMEServer.csv`` in one folder);
* activity: the first folder under the dataset root (``ROOT/ACTIVITY/...``); for sessions right
  in the root, the activity a project file records, else the session name without a trailing
  repetition number (``push_3`` -> ``push``);
* repetition: the trailing number of the session name (``push_rep2``, ``trial03``) when every
  session of the activity has a distinct one (or the repetition a project file records), else
  the sessions' sorted order.

Files of other kinds are skipped (and listed by ``xhap data index``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..traces.formats import is_project_csv
from ..traces.loaders import is_tum
from ..traces.tables import TraceFileError
from .entry import Entry

TEXT = (".csv", ".txt", ".tsv", ".dat")
_TRAILING = re.compile(r"^(.*?)[\s_\-.]*(?:rep|run|trial|take|session|s)?[\s_\-.]*(\d+)\Z",
                       re.IGNORECASE)


def split_name(stem: str) -> tuple[str, int | None]:
    """'push_rep2' -> ('push', 2); 'tap' -> ('tap', None)."""
    m = _TRAILING.match(stem)
    if not m:
        return stem, None
    return (m.group(1) or stem[: m.start(2)] or stem), int(m.group(2))


def _project_meta(path: Path) -> dict:
    if path.suffix.lower() == ".npz":
        import numpy as np

        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
        except Exception:  # a broken file is reported when it is loaded
            return {}
        return meta if isinstance(meta, dict) else {}
    try:
        with open(path, encoding="utf-8-sig") as fh:
            first = fh.readline()
        meta = json.loads(first.split(" ", 3)[3]) if first.count(" ") >= 3 else {}
    except (OSError, ValueError, UnicodeDecodeError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _kind(path: Path) -> str | None:
    low = path.name.lower()
    if path.suffix.lower() == ".npz":
        return "xhap-npz"
    if low.endswith("client.csv") or low.endswith("server.csv"):
        return "kinaesthetic"
    if path.suffix.lower() in TEXT:
        if is_project_csv(path):
            return "xhap-csv"
        if is_tum(path):
            return "tum"
    return None


def _pair_name(path: Path) -> str:
    return path.name[: -len("client.csv")]


def find_sessions(root: Path) -> tuple[list[dict], list[Path]]:
    """Raw sessions under ``root`` (path, files, format, stem, activity hint) and the files
    skipped. A Kinaesthetic half without its other half is an error naming the file."""
    sessions, skipped = [], []
    files = sorted(p for p in root.rglob("*") if p.is_file() and not p.name.startswith("."))
    by_low = {str(p).lower(): p for p in files}
    for p in files:
        kind = _kind(p)
        if kind is None:
            if p.name != "dataset.toml":
                skipped.append(p)
            continue
        if kind == "kinaesthetic":
            low = str(p).lower()
            if low.endswith("server.csv"):
                if low[: -len("server.csv")] + "client.csv" not in by_low:
                    raise TraceFileError(f"{p}: missing the other half of the Kinaesthetic "
                                         f"pair (no matching *Client.csv)")
                continue
            other = by_low.get(low[: -len("client.csv")] + "server.csv")
            if other is None:
                raise TraceFileError(f"{p}: missing the other half of the Kinaesthetic pair "
                                     f"(no matching *Server.csv)")
            stem = _pair_name(p).rstrip("_- ") or p.parent.name
            sessions.append({"path": p, "files": (p, other), "format": kind, "stem": stem})
            continue
        meta = _project_meta(p) if kind.startswith("xhap") else {}
        sessions.append({"path": p, "files": (p,), "format": kind, "stem": p.stem,
                         "meta": meta})
    return sessions, skipped


def discover(root: Path) -> tuple[list[Entry], list[Path]]:
    """Entries of every session under ``root`` by the folder convention."""
    raw, skipped = find_sessions(root)
    if not raw:
        raise TraceFileError(f"{root}: no recognised session (xhap CSV/NPZ, TUM MP/MV/SF "
                             f"files or Kinaesthetic *Client.csv/*Server.csv pairs)")
    groups: dict[str, list[tuple[dict, int | None]]] = {}
    for s in raw:
        rel = s["path"].relative_to(root)
        meta = s.get("meta", {})
        name_act, name_rep = split_name(s["stem"])
        if len(rel.parts) > 1:
            activity, rep = rel.parts[0], name_rep
        else:
            activity = str(meta.get("activity") or name_act)
            rep = meta.get("repetition", name_rep)
            rep = int(rep) if isinstance(rep, (int, float)) and not isinstance(rep, bool) \
                else name_rep
        groups.setdefault(activity, []).append((s, rep))
    entries = []
    for activity, items in groups.items():
        reps = [r for _, r in items]
        if None in reps or len(set(reps)) != len(reps):       # fall back to sorted order
            items = sorted(items, key=lambda it: str(it[0]["path"]))
            reps = list(range(len(items)))
        for (s, _), r in zip(items, reps):
            entries.append(Entry(s["path"], tuple(s["files"]), s["format"], activity, int(r)))
    entries.sort(key=lambda e: (e.activity, e.repetition))
    return entries, skipped
