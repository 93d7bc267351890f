"""Atomic file output: a reader never sees a half-written file.

Every writer here writes to a temporary file in the destination folder, flushes it to disk and
renames it over the target (``os.replace`` is atomic on POSIX and Windows within one file system).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def cache_home() -> Path:
    """The user's xhap cache: ``$XHAP_CACHE``, else ``$XDG_CACHE_HOME/xhap``, else
    ``~/.cache/xhap`` (the default dataset and the compiled native kernel live here)."""
    env = os.environ.get("XHAP_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "xhap"


@contextmanager
def atomic_path(target: str | os.PathLike, suffix: str = ""):
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    On an exception the temporary file is removed and ``target`` is left untouched.
    """
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or ".tmp",
                                   dir=target.parent)
    except OSError as exc:              # name the file the user asked for, not our temp file
        from .errors import XhapError

        raise XhapError(f"{target}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield Path(tmp)
        # mkstemp makes 0600, and a writer that recreates the file (safetensors) keeps that:
        # the file gets ordinary permissions once written, whoever wrote it
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text(target: str | os.PathLike, text: str) -> Path:
    with atomic_path(target) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(target)


def write_json(target: str | os.PathLike, obj: Any) -> Path:
    return write_text(target, json.dumps(obj, indent=2, sort_keys=False, default=_json_default)
                      + "\n")


def write_with(target: str | os.PathLike, writer: Callable[[Path], None],
               suffix: str = "") -> Path:
    """Run ``writer(tmp_path)`` (e.g. ``fig.savefig``) and move the result onto ``target``."""
    with atomic_path(target, suffix=suffix or Path(target).suffix) as tmp:
        writer(tmp)
    return Path(target)


def write_csv(target: str | os.PathLike, header: list[str], rows) -> Path:
    lines = [",".join(header)]
    for row in rows:
        lines.append(",".join(_fmt(v) for v in row))
    return write_text(target, "\n".join(lines) + "\n")


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _stamp_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def write_stamp(path: str | os.PathLike) -> Path:
    """Record ``path``'s sha256 beside it (``NAME.sha256``), after the file is complete: a cache
    entry is trusted only while :func:`stamp_ok` finds the two agree."""
    import hashlib

    path = Path(path)
    return write_text(_stamp_path(path), hashlib.sha256(path.read_bytes()).hexdigest() + "\n")


def stamp_ok(path: str | os.PathLike) -> bool:
    """``path`` exists and is byte for byte what :func:`write_stamp` recorded."""
    import hashlib

    path = Path(path)
    try:
        want = _stamp_path(path).read_text().strip()
        return want == hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return False


@contextmanager
def waiting_lock(path: str | os.PathLike):
    """Hold an exclusive advisory lock on ``path`` (created), waiting for another holder: two
    processes that would fill the same cache (two test workers, two commands) fill it once,
    one after the other. Without ``fcntl`` (not POSIX) it does not lock."""
    try:
        import fcntl
    except ImportError:                 # pragma: no cover - not POSIX
        yield
        return
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)

