"""The libxhap bundle: one versioned, little-endian file that the C library reads
(``xhap export --format c``; the layout is in ``native/bundle.c``'s header and docs/libxhap.md).

    write_bundle(load("xhap"), "out/xhap.bundle")           # a loaded receiver
    read_bundle("out/xhap.bundle") -> Bundle(model, window, ..., tensors)

What it holds per model: ``zoh`` / ``linear`` only their window; ``ridge`` ``mean``, ``std``,
``W``, ``b`` (float64, as fitted); ``kalman`` ``gains`` [L, 2] (float64); ``xhap`` the
core's tensors (float32, torch's names and shapes), the normaliser and its output mode (absolute,
delta on the last force, delta on a ridge base with ``anchor.*``) in the header. Every bundle
carries its weights manifest as the uint8 tensor ``manifest.json``, and a receiver with a
hand-over in a burst (:mod:`xhap.handover`) the float64 tensor ``handover`` (n, m).
Other models are refused: libxhap does not run them (their portable export is ONNX).
"""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import XhapError
from ..estimators.spec import window_of
from ..io import atomic_path

MAGIC = b"XHAPBNDL"
VERSION = 1
HEADER = 256
ENTRY = 96
DTYPES = {np.dtype("<f4"): 0, np.dtype("<f8"): 1, np.dtype("u1"): 2}
CODES = {v: k for k, v in DTYPES.items()}
MODELS = ("zoh", "linear", "ridge", "kalman", "xhap")
MAX_WINDOW = 256                           # XB_MAX_WINDOW of the C reader
OUTPUTS = {"absolute": 0, "delta": 1}
BASES = {"none": 0, "zoh": 1, "ridge": 2}
# the kernel's tensors, in the order it reads them (xhap.realtime.native.PARAM_ORDER)
XHAP_TENSORS = tuple(f"core.gru_{g}.{k}_l0" for g in ("top", "op")
                     for k in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")) + tuple(
    f"core.{m}.{k}" for m in ("w_q", "w_k", "w_v", "w_o", "head.0", "head.2")
    for k in ("weight", "bias"))


@dataclass
class Bundle:
    model: str
    window: int
    output: str = "absolute"
    base: str = "none"
    norm: np.ndarray = field(default_factory=lambda: np.zeros(21, np.float32))
    config: tuple = (0,) * 8
    dataset: str = ""
    tensors: dict = field(default_factory=dict)

    @property
    def manifest(self) -> dict:
        raw = self.tensors.get("manifest.json")
        return json.loads(bytes(raw).decode()) if raw is not None else {}


def is_xhap(est) -> bool:
    """Whether ``est`` is a loaded xhap (a torch module whose core is XHap)."""
    return type(getattr(getattr(est, "module", None), "core", None)).__name__ == "XHap"


def from_receiver(est, window: int | None = None) -> Bundle:
    """The bundle of a loaded receiver (``window`` for those that take any; default 20)."""
    name = getattr(est, "name", None) or getattr(est, "spec_name", None)
    cls = type(est).__name__
    L = window_of(est, window or 20)
    if not 1 <= L <= MAX_WINDOW:
        raise XhapError(f"libxhap takes windows of 1..{MAX_WINDOW}, got {L}")
    man = dict(getattr(est, "manifest", None) or {})
    if cls == "ZeroOrderHold":
        b = Bundle("zoh", L)
    elif cls == "LinearExtrapolation":
        b = Bundle("linear", L)
    elif cls == "Ridge":
        b = Bundle("ridge", L, tensors={k: np.asarray(v, "<f8")
                                        for k, v in est.state().items()})
    elif cls == "Kalman":
        b = Bundle("kalman", L, tensors={"gains": np.asarray(est.state()["gains"], "<f8")})
    elif is_xhap(est):
        b = _xhap(est, L)
    else:
        raise XhapError(f"libxhap runs {', '.join(MODELS)}; {name or cls} is not one of them "
                        f"(export it with --format onnx)")
    ho = getattr(est, "handover", None)
    if ho is not None and ho.active:     # the hand-over in a burst (-1: never)
        b.tensors["handover"] = np.array([ho.n, ho.m], "<f8")
    b.dataset = str(man.get("dataset") or "")[:63]
    man.setdefault("model", b.model)
    man.setdefault("window", L)
    b.tensors["manifest.json"] = np.frombuffer(json.dumps(man, sort_keys=True).encode(), "u1")
    return b


def _xhap(est, L: int) -> Bundle:
    mod = est.module
    st = {k: v.detach().cpu().numpy() for k, v in mod.state_dict().items()}
    c = mod.core.cfg
    ds = st.get("delta_std", np.zeros(3, np.float32))
    norm = np.concatenate([st["force_mean"], st["force_std"], st["op_mean"], st["op_std"],
                           ds]).astype(np.float32)
    tensors = {k: np.asarray(st[k], "<f4") for k in XHAP_TENSORS}
    if mod.base == "ridge":
        tensors.update({f"anchor.{k}": np.asarray(st[f"anchor.{k}"], "<f8")
                        for k in ("mean", "std", "W", "b")})
    return Bundle("xhap", L, mod.output, mod.base, norm,
                  (c.d_top, c.d_op, c.d_model, c.n_heads, c.d_hidden, 0, 0, 0), tensors=tensors)


def _pad(s: str, n: int) -> bytes:
    """A NUL-padded field of n bytes: printable ASCII, at most n - 1 characters (the C
    reader's rule)."""
    if not (s.isascii() and s.isprintable()) or len(s) >= n:
        raise XhapError(f"bundle: {s!r} is not printable ASCII of at most {n - 1} characters")
    return s.encode("ascii").ljust(n, b"\0")


def encode(b: Bundle) -> bytes:
    """The bundle's bytes (tensors 64-byte aligned, the CRC-32 last)."""
    names = list(b.tensors)
    offset = HEADER + ENTRY * len(names)
    table, blobs = [], []
    for name in names:
        a = np.ascontiguousarray(b.tensors[name])
        a = a.astype(a.dtype.newbyteorder("<")) if a.dtype.byteorder == ">" else a
        if a.dtype not in DTYPES or a.ndim > 4:
            raise XhapError(f"bundle: tensor {name!r} is {a.dtype} with {a.ndim} dimensions")
        offset = -(-offset // 64) * 64
        shape = list(a.shape) + [0] * (4 - a.ndim)
        table.append(_pad(name, 48) + struct.pack("<II4IQQ8x", DTYPES[a.dtype], a.ndim, *shape,
                                                  offset, a.nbytes))
        blobs.append((offset, a.tobytes()))
        offset += a.nbytes
    size = offset + 4
    head = (MAGIC + struct.pack("<IIQ", VERSION, HEADER, size) + _pad(b.model, 32)
            + struct.pack("<IIII", b.window, len(names), OUTPUTS[b.output], BASES[b.base])
            + np.asarray(b.norm, "<f4").tobytes() + struct.pack("<8i", *b.config)
            + _pad(b.dataset, 64) + b"\0" * 4)
    out = bytearray(size)
    out[:HEADER] = head
    out[HEADER:HEADER + ENTRY * len(names)] = b"".join(table)
    for off, raw in blobs:
        out[off:off + len(raw)] = raw
    out[-4:] = struct.pack("<I", zlib.crc32(bytes(out[:-4])))
    return bytes(out)


def decode(raw: bytes) -> Bundle:
    """The inverse of :func:`encode`, for tests and tools: it checks the magic, version, length
    and checksum; the C reader (``bundle.c``) is the one that checks every field."""
    if raw[:8] != MAGIC or len(raw) < HEADER + 4:
        raise XhapError("not an xhap bundle")
    version, header, size = struct.unpack_from("<IIQ", raw, 8)
    if version != VERSION or header != HEADER or size != len(raw):
        raise XhapError("bundle version, header size or length does not match")
    if struct.unpack_from("<I", raw, size - 4)[0] != zlib.crc32(raw[:-4]):
        raise XhapError("bundle checksum mismatch")
    model = raw[24:56].rstrip(b"\0").decode()
    window, n, output, base = struct.unpack_from("<IIII", raw, 56)
    norm = np.frombuffer(raw, "<f4", 21, 72).copy()
    config = struct.unpack_from("<8i", raw, 156)
    dataset = raw[188:252].rstrip(b"\0").decode()
    tensors = {}
    for i in range(n):
        e = HEADER + i * ENTRY
        name = raw[e:e + 48].rstrip(b"\0").decode()
        dtype, ndim, *shape = struct.unpack_from("<II4I", raw, e + 48)
        off, nbytes = struct.unpack_from("<QQ", raw, e + 72)
        dt = CODES[dtype]
        tensors[name] = np.frombuffer(raw, dt, nbytes // dt.itemsize, off).reshape(
            shape[:ndim]).copy()
    return Bundle(model, window, {v: k for k, v in OUTPUTS.items()}[output],
                  {v: k for k, v in BASES.items()}[base], norm, config, dataset, tensors)


def write_bundle(est, path: str | Path, window: int | None = None) -> Path:
    """Write ``est``'s bundle to ``path`` atomically."""
    raw = encode(from_receiver(est, window))
    with atomic_path(path, suffix=".bundle") as tmp:
        Path(tmp).write_bytes(raw)
    return Path(path)


def read_bundle(path: str | Path) -> Bundle:
    return decode(Path(path).read_bytes())
