"""Outputs never replace inputs, and never replace other files silently.

Every command that writes a file or a folder checks its output here first: an output that *is*
one of the command's inputs (the same resolved path, or the same file through a link) is
refused; an existing file is refused unless the user said ``--force``; a folder that will be
filled must be new or empty. Each refusal is one :class:`~xhap.errors.XhapError` line (exit 2),
before any work starts. Folders are filled in a temporary sibling and renamed into place
(:func:`fresh_folder`), so a reader never sees half of one and two runs on the same folder
cannot interleave.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import XhapError


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists() and os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return a.resolve() == b.resolve()


def check_file(out, inputs=(), force: bool = False, what: str = "--out") -> Path:
    """``out`` may be written: not one of ``inputs``, not a folder, and not an existing file
    unless ``force``; its folder must exist."""
    out = Path(out)
    for i in inputs:
        if i is not None and _same(out, Path(i)):
            raise XhapError(f"{what} {out} is an input of this command; it would be replaced")
    if out.is_dir():
        raise XhapError(f"{what} {out} is a folder, not a file")
    if out.exists() and not force:
        raise XhapError(f"{what} {out} exists (--force replaces it)")
    if not out.parent.is_dir():
        raise XhapError(f"{what} {out}: folder {out.parent} does not exist")
    return out


def check_folder(out, inputs=(), what: str = "--out") -> Path:
    """``out`` may be filled: not one of ``inputs`` (or inside one), and new or empty."""
    out = Path(out)
    for i in inputs:
        if i is None:
            continue
        i = Path(i).resolve()
        o = out.resolve()
        if o == i or i in o.parents or o in i.parents:
            raise XhapError(f"{what} {out} overlaps the input {i}")
    if out.exists() and not out.is_dir():
        raise XhapError(f"{what} {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise XhapError(f"{what} {out} is not empty (choose a new or empty folder)")
    return out


@contextmanager
def fresh_folder(out, what: str = "--out"):
    """Yield a temporary sibling of ``out`` to fill; on success it is renamed to ``out``
    (which must then still be new or empty), on failure removed. ``out`` is never partly
    written, and a concurrent run that got there first makes this one fail with one line."""
    out = Path(out)
    check_folder(out, what=what)
    with _filled_beside(out) as tmp:
        yield tmp
        try:
            if out.is_dir():
                out.rmdir()                 # empty (checked); fails if someone filled it
        except OSError:
            raise XhapError(f"{what} {out} was filled by another run meanwhile; nothing "
                            f"written") from None


@contextmanager
def _filled_beside(out: Path):
    """A temporary sibling of ``out``: renamed onto ``out`` (replacing a previous folder
    there) when the block completes, removed when it fails. The previous folder is moved
    aside first and deleted only after the new one is in place."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        yield tmp
        replace_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def replace_folder(src: Path, dst: Path) -> Path:
    """Rename the folder ``src`` onto ``dst`` (same parent filesystem). A previous ``dst`` is
    moved aside first and deleted only after ``src`` is in place, so at every moment ``dst``
    is either the old folder or the new one, never a mix."""
    src, dst = Path(src), Path(dst)
    old = None
    if dst.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{dst.name}.", suffix=".old", dir=dst.parent))
        old.rmdir()
        os.rename(dst, old)
    try:
        os.rename(src, dst)
    except BaseException:
        if old is not None and not dst.exists():
            os.rename(old, dst)                 # put the previous folder back
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return dst


RUN_MARKER = "run.json"          # written last into a run folder: its presence means complete


def lock(out, what: str = "--out") -> Path:
    """Take ``.NAME.lock`` beside ``out`` (this process's pid in it), or refuse when a live
    process holds it; a lock left by a killed run is taken over."""
    out = Path(out)
    path = out.parent / f".{out.name}.lock"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(path.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            alive = False
            if pid > 0:
                try:
                    os.kill(pid, 0)
                    alive = True
                except ProcessLookupError:
                    alive = False
                except PermissionError:
                    alive = True
            if alive:
                raise XhapError(f"{what} {out} is being written by another run (process {pid}; "
                                f"{path})") from None
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(str(os.getpid()))
        return path
    raise XhapError(f"{what} {out}: cannot take the lock {path}")


def check_run_folder(out, force: bool = False, what: str = "--out") -> Path:
    """``out`` may receive a run: new, empty, or an earlier xhap run (it holds ``run.json``, or
    a ``results.json`` from before run.json existed); another non-empty folder only with
    ``force``. Commands call it before their work, :func:`run_folder` again at the start."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise XhapError(f"{what} {out} exists and is not a folder")
    ours = (out / RUN_MARKER).is_file() or (out / "results.json").is_file()
    if out.is_dir() and any(out.iterdir()) and not ours and not force:
        raise XhapError(f"{what} {out} holds files that are not an xhap run (no {RUN_MARKER}); "
                        f"choose a new folder, or --force replaces it")
    return out


@contextmanager
def run_folder(out, force: bool = False, what: str = "--out"):
    """Yield a temporary sibling of the run folder ``out`` to fill; when the block completes
    (call :func:`seal` in it last) the previous folder is replaced by it, else the temporary
    one is removed and the previous folder stays byte for byte as it was
    (:func:`check_run_folder` says which ``out`` may be replaced). A second run on the same
    folder while this one is running is refused (a lock file beside it)."""
    out = check_run_folder(out, force, what)
    out.parent.mkdir(parents=True, exist_ok=True)
    held = lock(out, what)
    try:
        with _filled_beside(out) as tmp:
            yield tmp
    finally:
        held.unlink(missing_ok=True)


def seal(folder, meta: dict) -> Path:
    """Write ``run.json`` into ``folder`` last: ``meta`` (command, config hash, versions,
    start and end) and every file with its size and sha256."""
    import hashlib
    import json

    from .io import write_json

    folder = Path(folder)
    files = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name != RUN_MARKER:
            files[str(p.relative_to(folder))] = {
                "bytes": p.stat().st_size, "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
    return write_json(folder / RUN_MARKER, {**json.loads(json.dumps(meta, default=str)),
                                            "files": files})
