"""Scores kept on disk, so that the same receiver is never scored twice on the same data.

A score (``xhap evaluate``'s Table II metrics or burst horizon of one receiver) is stored under
a key made of everything it depends on: the receiver (its name, class, window and every weight,
hashed), the exact input arrays it was scored on (hashed), the settings of the call, and the
xhap source code itself (a hash of every source and data file of the package, so a code
change never reads a stale score). Files live in ``$XHAP_CACHE/scores/``
(:func:`xhap.io.cache_home`), one JSON per score, written atomically; a file that does not
parse is ignored and rewritten. Latency is a measurement of the machine, never cached.
``[compute] cache = false`` or ``--no-cache`` turns it off.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from .io import cache_home, write_json

VERSION = 1
BUILT = {".pyc", ".pyo", ".so", ".o", ".a", ".dylib", ".dll"}   # not part of code_hash


@lru_cache(maxsize=1)
def code_hash() -> str:
    """sha256 of every file of the installed package that is not a build product: the
    sources (``.py``, the native kernel's ``.c`` / ``.h``) and the package data (the FEC
    tables, the shipped weights and their manifests, ...); path and bytes, sorted."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(q for q in root.rglob("*") if q.is_file() and "__pycache__" not in q.parts
                    and q.suffix not in BUILT):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _update(h, obj) -> None:
    """Feed ``obj`` to the hash ``h`` unambiguously: every item carries its type and, for
    containers, its length, so that ``[1, 3]`` and ``[13]``, or ``{"a": {"b": 1}}`` and
    ``{"ab": 1}``, never hash alike."""
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"A{a.dtype.str}{a.shape}:{a.nbytes}:".encode())
        h.update(a.tobytes())
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}:".encode())
        for k in sorted(obj, key=str):
            _update(h, k)
            _update(h, obj[k])
    elif isinstance(obj, (list, tuple)):
        h.update(f"{'L' if isinstance(obj, list) else 'T'}{len(obj)}:".encode())
        for v in obj:
            _update(h, v)
    else:
        r = repr(obj).encode()
        h.update(f"{type(obj).__name__}{len(r)}:".encode())
        h.update(r)


def receiver_hash(est) -> str:
    """What a receiver's scores depend on: name, class, window, weights, and its hand-over in a
    burst (:mod:`xhap.handover`) where it has one."""
    h = hashlib.sha256()
    _update(h, [getattr(est, "name", ""), type(est).__qualname__, getattr(est, "window", None)])
    ho = getattr(est, "handover", None)
    if ho is not None and ho.n is not None:
        _update(h, ["handover", ho.n, ho.m])
    module = getattr(est, "module", None)
    if module is not None:
        _update(h, {k: v.detach().cpu().numpy() for k, v in module.state_dict().items()})
    for attr in ("state", "hyper"):
        fn = getattr(est, attr, None)
        if callable(fn):
            _update(h, fn())
    return h.hexdigest()


def data_hash(*arrays) -> str:
    h = hashlib.sha256()
    _update(h, list(arrays))
    return h.hexdigest()


class ScoreCache:
    """``get_or(kind, est, data, settings, compute)``: the stored score, else ``compute()``
    stored. ``enabled=False``: always compute, never read or write."""

    def __init__(self, enabled: bool = True, root: Path | None = None):
        self.enabled = enabled
        self.root = root or cache_home() / "scores"
        self.hits = 0

    def key(self, kind: str, est, data: str, settings: dict) -> str:
        h = hashlib.sha256()
        _update(h, [VERSION, kind, code_hash(), receiver_hash(est), data, settings])
        return h.hexdigest()[:32]

    def _path(self, kind: str, est, data: str, settings: dict) -> Path:
        return self.root / f"{kind}-{self.key(kind, est, data, settings)}.json"

    def get(self, kind: str, est, data: str, settings: dict):
        """The stored score, or None (also when disabled)."""
        if not self.enabled:
            return None
        try:
            value = json.loads(self._path(kind, est, data, settings).read_text())["value"]
        except (OSError, ValueError, KeyError, TypeError):
            return None
        self.hits += 1
        return value

    def put(self, kind: str, est, data: str, settings: dict, value) -> None:
        """Store ``value`` (nothing when disabled)."""
        if not self.enabled:
            return
        try:
            write_json(self._path(kind, est, data, settings), {"kind": kind, "value": value})
        except OSError:
            pass                      # a read-only cache costs the reuse, not the result

    def get_or(self, kind: str, est, data: str, settings: dict, compute):
        value = self.get(kind, est, data, settings)
        if value is None:
            value = compute()
            self.put(kind, est, data, settings, value)
        return value
