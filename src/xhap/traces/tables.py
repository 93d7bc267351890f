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
    """Read a numeric table with an optional header row.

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
        raise TraceFileError(f"{path}:{lines[k]}: {what} timestamp {t[k]!r} after {t[k - 1]!r}")
    rate = 1.0 / float(np.median(dt))
    if expected_hz is not None and abs(rate - expected_hz) > tolerance * expected_hz:
        raise TraceFileError(f"{path}: sample rate {rate:.1f} Hz is far from the expected "
                             f"{expected_hz:g} Hz")
    return rate
