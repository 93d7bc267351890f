"""Strict text-table reading: every problem is reported with file, line and column."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import XhapError


class TraceFileError(XhapError):
    """A trace file is malformed; the message names the file and the line or column."""


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return line.split()
    return [f.strip() for f in line.split(delimiter)]


def sniff_delimiter(line: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return None  # whitespace


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def read_table(path: str | Path, comment: str = "#") -> tuple[list[str] | None, np.ndarray,
                                                                list[int]]:
    """Read a numeric table with an optional header row (pyarrow's C parser for well-formed
    files, the strict line-by-line reader for everything else and for the error message).

    Returns (header or None, data [rows, cols] float64, 1-based line number of each row).
    Raises :class:`TraceFileError` for an empty file, a row with the wrong number of fields
    (truncated), a field that is not a number, or NaN/inf, naming the line and column.
    """
    path = Path(path)
    size = path.stat().st_size if path.is_file() else 0
    limit = max_table_bytes()
    if size > limit:
        raise TraceFileError(f"{path}: {size / 2**20:,.0f} MiB is more than the "
                             f"{limit / 2**20:,.0f} MiB a text trace may have (parsing takes "
                             f"about 4x its size in memory; XHAP_MAX_TRACE_MB raises it): split "
                             f"it, or convert it to NPZ")
    from ..resources import require_memory

    require_memory(4 * size, f"reading the text trace {path} ({size / 2**20:,.0f} MiB)",
                   "convert it to NPZ, or split it")
    fast = _read_fast(path, comment)
    if fast is not None:
        return fast
    if size > STRICT_LIMIT:
        raise TraceFileError(f"{path}: not a plain table (comments or blank lines inside, or a "
                             f"malformed row) and {size / 2**20:,.0f} MiB: only files under "
                             f"{STRICT_LIMIT / 2**20:.0f} MiB are read line by line; remove "
                             f"those lines (or convert it to NPZ)")
    return read_table_strict(path, comment)


# Text traces are parsed whole: the fast reader holds the bytes, the table and the array (about
# 4x the file); the line-by-line reader builds Python floats (about 30x), so it takes only
# small files. 256 MiB is ~45 minutes of a 1 kHz, 9-column recording.
MAX_TABLE_MB = 256
STRICT_LIMIT = 32 * 2**20


def max_table_bytes() -> int:
    import os

    try:
        mb = float(os.environ.get("XHAP_MAX_TRACE_MB", MAX_TABLE_MB))
    except ValueError:
        mb = MAX_TABLE_MB
    return int(mb * 2**20)


def _read_fast(path: Path, comment: str):
    """pyarrow.csv over a delimited file without interior comments or blank lines; None when
    anything is unusual (the strict reader then parses it and names the problem)."""
    try:
        import pyarrow as pa
        from pyarrow import csv as pacsv
    except ImportError:
        return None
    try:
        raw = path.read_bytes()
    except OSError:
        return None
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    pos, skip, first = 0, 0, None
    while pos < len(raw):                                # leading comments and blank lines
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        line = raw[pos:end].decode("utf-8", "replace").strip()
        if line and not line.startswith(comment):
            first = line
            break
        pos, skip = end + 1, skip + 1
    if first is None:
        return None
    delim = sniff_delimiter(first)
    body = raw[pos:]
    if delim is None or b"\n" + comment.encode() in body or b"\n\n" in body.replace(b"\r", b""):
        return None
    fields = _split(first, delim)
    header = None if all(_is_number(f) for f in fields if f != "") else fields
    try:
        names = [f"c{j}" for j in range(len(fields))]
        # one thread: pyarrow's thread pool can abort the interpreter at exit ("terminate
        # called without an active exception", seen beside torch); files are parsed one by one
        table = pacsv.read_csv(pa.py_buffer(body), read_options=pacsv.ReadOptions(
            column_names=names, skip_rows=1 if header else 0, use_threads=False),
            parse_options=pacsv.ParseOptions(delimiter=delim),
            convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in names}))
        data = np.column_stack([table.column(n).to_numpy(zero_copy_only=False)
                                for n in names]) if table.num_rows else None
    except (pa.ArrowInvalid, pa.ArrowTypeError, ValueError):
        return None
    if data is None or not np.isfinite(data).all():
        return None
    first_line = skip + (2 if header else 1)             # 1-based line of the first data row
    return header, np.ascontiguousarray(data, np.float64), np.arange(data.shape[0]) + first_line


def read_table_strict(path: str | Path, comment: str = "#") -> tuple[list[str] | None,
                                                                     np.ndarray, list[int]]:
    """Read a numeric table with an optional header row, line by line.

    Returns (header or None, data [rows, cols] float64, 1-based line number of each row).
    Raises :class:`TraceFileError` for an empty file, a row with the wrong number of fields
    (truncated), a field that is not a number, or NaN/inf, naming the line and column.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TraceFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TraceFileError(f"{path}: cannot read: {exc}") from None
    lines = text.splitlines()
    body = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not
            ln.lstrip().startswith(comment)]
    if not body:
        raise TraceFileError(f"{path}: empty file (no data rows)")
    delim = sniff_delimiter(body[0][1])
    first = _split(body[0][1], delim)
    header = None
    if not all(_is_number(f) for f in first if f != ""):
        header = first
        body = body[1:]
        if not body:
            raise TraceFileError(f"{path}: header but no data rows")
    ncol = len(header) if header else len(first)
    rows, numbers = [], []
    for lineno, ln in body:
        fields = _split(ln, delim)
        if delim is not None and fields and fields[-1] == "" and len(fields) == ncol + 1:
            fields = fields[:-1]                       # tolerate a trailing delimiter
        if len(fields) != ncol:
            kind = "truncated row" if len(fields) < ncol else "too many fields"
            raise TraceFileError(f"{path}:{lineno}: {kind}: expected {ncol} fields, got "
                                 f"{len(fields)}")
        try:
            vals = [float(f) for f in fields]
        except ValueError:
            for j, f in enumerate(fields):
                if not _is_number(f):
                    raise TraceFileError(f"{path}:{lineno}: column {_col(header, j)}: not a "
                                         f"number: {f!r}") from None
            raise
        for j, v in enumerate(vals):
            if not math.isfinite(v):
                raise TraceFileError(f"{path}:{lineno}: column {_col(header, j)}: "
                                     f"non-finite value {fields[j]!r}")
        rows.append(vals)
        numbers.append(lineno)
    return header, np.asarray(rows, dtype=np.float64), numbers


def _col(header, j: int) -> str:
    return f"'{header[j]}'" if header and j < len(header) else str(j + 1)


def check_time(path, t: np.ndarray, lines: list[int], expected_hz: float | None,
               tolerance: float = 0.2) -> float:
    """Timestamps must be strictly increasing and (if given) near the expected rate."""
    if t.size < 2:
        raise TraceFileError(f"{path}: fewer than 2 samples")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        what = "duplicate" if dt[bad[0]] == 0 else "decreasing"
        raise TraceFileError(f"{path}:{lines[k]}: {what} timestamp {float(t[k])!r} after "
                             f"{float(t[k - 1])!r}")
    rate = 1.0 / float(np.median(dt))
    if expected_hz is not None and abs(rate - expected_hz) > tolerance * expected_hz:
        raise TraceFileError(f"{path}: sample rate {rate:.1f} Hz is far from the expected "
                             f"{expected_hz:g} Hz")
    return rate
