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
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        yield tmp
        try:
            if out.is_dir():
                out.rmdir()                 # empty (checked); fails if someone filled it
            os.rename(tmp, out)
        except OSError:
            raise XhapError(f"{what} {out} was filled by another run meanwhile; nothing "
                            f"written") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
