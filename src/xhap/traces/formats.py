"""The project's own trace files: one session per file, CSV or NPZ.

Schema (units in the column names; SI throughout)::

    t_s, pos_x_m, pos_y_m, pos_z_m, vel_x_mps, vel_y_mps, vel_z_mps,
    force_x_n, force_y_n, force_z_n [, contact]

* CSV: the first line is ``# xhap-trace 1 {json metadata}``, then the header, then one row per
  sample. ``contact`` (0 free, 1 rigid surface, 2 movable object) is present for simulated data.
* NPZ: arrays ``t`` [n], ``pos``/``vel``/``force`` [n, 3], optional ``contact`` [n] int8, and
  ``meta`` (the JSON metadata as a 0-d unicode array). Loaded with ``allow_pickle=False``.
Writes are atomic.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from ..io import atomic_path, write_text
from .bounds import DEFAULT, Bounds
from .schema import Trace
from .tables import TraceFileError, check_time, read_table

MAGIC = "# xhap-trace 1 "
COLUMNS = ["t_s", "pos_x_m", "pos_y_m", "pos_z_m", "vel_x_mps", "vel_y_mps", "vel_z_mps",
           "force_x_n", "force_y_n", "force_z_n"]


def save_npz(trace: Trace, path: str | Path) -> Path:
    arrays = {"t": trace.t, "pos": trace.pos, "vel": trace.vel, "force": trace.force,
              "meta": np.array(json.dumps(trace.meta))}
    if trace.contact is not None:
        arrays["contact"] = trace.contact.astype(np.int8)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return Path(path)


def _array(z, key: str, path: Path, ndim: int) -> np.ndarray:
    a = z[key]
    if not (np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_) or \
            np.issubdtype(a.dtype, np.complexfloating):
        raise TraceFileError(f"{path}: array '{key}' is {a.dtype}, not numeric")
    if a.ndim != ndim:
        raise TraceFileError(f"{path}: array '{key}' has {a.ndim} dimensions, expected {ndim}")
    return a


def _npz_bytes(path: Path) -> int:
    """The arrays' size once unpacked (from the zip directory, before anything is read): a
    small file can hold gigabytes of zeros. 0 when it is not a zip (np.load then says why)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return sum(i.file_size for i in z.infolist())
    except (OSError, zipfile.BadZipFile, ValueError):
        return 0


def load_npz(path: str | Path, bounds: Bounds = DEFAULT) -> Trace:
    from ..resources import require_memory

    path = Path(path)
    # the arrays as stored plus their float64 copies
    require_memory(2 * _npz_bytes(path), f"loading the NPZ trace {path}", "split it")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("t", "pos", "vel", "force") if k not in z.files]
            if missing:
                raise TraceFileError(f"{path}: missing array(s) {', '.join(missing)}")
            meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
            if not isinstance(meta, dict):
                raise TraceFileError(f"{path}: 'meta' must be a JSON object, got "
                                     f"{type(meta).__name__}")
            t = _array(z, "t", path, 1).astype(np.float64)
            arrays = [_array(z, k, path, 2).astype(np.float64) for k in ("pos", "vel", "force")]
            contact = _array(z, "contact", path, 1) if "contact" in z.files else None
            if contact is not None and not np.issubdtype(contact.dtype, np.integer):
                raise TraceFileError(f"{path}: array 'contact' must hold integers")
    except TraceFileError:
        raise
    except FileNotFoundError:
        raise TraceFileError(f"{path}: no such file") from None
    except Exception as exc:  # untrusted bytes: numpy and zipfile raise many kinds on garbage
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TraceFileError(f"{path}: not a valid xhap NPZ trace: {msg}") from None
    if t.size < 2:
        raise TraceFileError(f"{path}: fewer than 2 samples")
    try:
        tr = Trace(t, *arrays, meta, contact)
    except ValueError as exc:
        raise TraceFileError(f"{path}: {exc}") from None
    if not np.isfinite(tr.t).all():
        row = int(np.flatnonzero(~np.isfinite(tr.t))[0])
        raise TraceFileError(f"{path}: array 't' row {row}: non-finite value")
    check_time(path, tr.t, list(range(len(tr))), None)
    bounds.check_trace(path, tr.t, tr.pos, tr.vel, tr.force)
    return tr


def save_csv(trace: Trace, path: str | Path) -> Path:
    buf = io.StringIO()
    buf.write(MAGIC + json.dumps(trace.meta) + "\n")
    cols = COLUMNS + (["contact"] if trace.contact is not None else [])
    buf.write(",".join(cols) + "\n")
    data = np.column_stack([trace.t, trace.pos, trace.vel, trace.force])
    fmt = ["%.6f"] + ["%.9g"] * 9
    if trace.contact is not None:
        data = np.column_stack([data, trace.contact])
        fmt.append("%d")
    np.savetxt(buf, data, delimiter=",", fmt=fmt)
    return write_text(path, buf.getvalue())


def is_project_csv(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8-sig") as fh:
            return fh.readline().startswith(MAGIC.strip())
    except (OSError, UnicodeDecodeError):
        return False


def load_csv(path: str | Path, expected_hz: float | None = None,
             bounds: Bounds = DEFAULT) -> Trace:
    path = Path(path)
    with open(path, encoding="utf-8-sig") as fh:
        first = fh.readline()
    meta = {}
    if first.startswith(MAGIC.strip()):
        try:
            meta = json.loads(first[len(MAGIC):])
        except json.JSONDecodeError:
            raise TraceFileError(f"{path}:1: metadata line is not valid JSON") from None
    header, data, lines = read_table(path)
    if header is None:
        raise TraceFileError(f"{path}: missing header row")
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise TraceFileError(f"{path}: missing column(s) {', '.join(missing)}")
    idx = [header.index(c) for c in COLUMNS]
    t = data[:, idx[0]]
    check_time(path, t, lines, expected_hz)
    bounds.check_trace(path, t, data[:, idx[1:4]], data[:, idx[4:7]], data[:, idx[7:10]], lines,
                       [f"'{c}'" for c in COLUMNS[1:]])
    contact = data[:, header.index("contact")].astype(np.int8) if "contact" in header else None
    return Trace(t, data[:, idx[1:4]], data[:, idx[4:7]], data[:, idx[7:10]], meta, contact)


def save(trace: Trace, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix == ".npz":
        return save_npz(trace, path)
    if path.suffix == ".csv":
        return save_csv(trace, path)
    raise ValueError(f"unknown trace format {path.suffix!r} (use .csv or .npz)")
