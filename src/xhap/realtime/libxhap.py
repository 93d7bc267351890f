"""libxhap from Python: build the C library and its programs from the package's sources, and
call a receiver through ctypes (tests, ``xhap bench latency --backends c``).

The sources are the ones CMake builds (``native/CMakeLists.txt``; docs/libxhap.md):
``xhap_kernel.c`` (the xhap forward, the same file the native backend compiles) and
``libxhap.c``, ``models.c``, ``bundle.c``, ``include/xhap.h``. The kernel is compiled with the
native backend's flags, so that xhap's estimates are bit for bit those of
:class:`~xhap.realtime.native.NativeXHap`; the rest with plain ``-O2`` in ISO C (no
reassociation: the classical receivers and the delta output then round as numpy does).
Builds are cached like the kernel's (``$XHAP_CACHE/native``).

    r = CReceiver("out/xhap.bundle")
    r.step(force [3] or None, operator_state [6]) -> [3]     # xhap_step
"""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
from pathlib import Path

import numpy as np

from ..errors import XhapError
from . import bundle, native

SRC = Path(__file__).with_name("native")
LIB_SOURCES = ("libxhap.c", "models.c", "bundle.c")
# every header beside the sources is in the build's key: one included later cannot go stale
HEADERS = tuple(sorted(str(p.relative_to(SRC)) for p in SRC.rglob("*.h")))
# -ffp-contract=off: clang fuses a*b+c into an FMA even in ISO C (gcc does not)
PLAIN = ["-O2", "-std=c99", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off"]
SANITIZE = ["-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all", "-std=c99", "-fPIC", "-ffp-contract=off"]
MODELS = bundle.MODELS      # what the C library runs: the bundle format's models, one list


def _kernel_object(cc: str, ident: str, sanitize: bool) -> Path:
    """xhap_kernel.c compiled as the native backend compiles it (or sanitized)."""
    heads = [SRC / "xhap_kernel.h"]
    if sanitize:     # optimised (and vectorised where the CPU allows): ASan's checks stay
        flags = [*SANITIZE, "-O2", *(f for f in native.native_flags()
                                      if f not in ("-O3", "-shared", "-std=c11"))]
        return native.compile_cached(cc, ident, [SRC / "xhap_kernel.c"], [*flags, "-c"],
                                     "xhap_kernel-asan", ".o", headers=heads)
    for flags in (native.native_flags(), native.PORTABLE_FLAGS):
        try:     # hidden: libxhap.so exports only the API, as the CMake build's does
            return native.compile_cached(cc, ident, [SRC / "xhap_kernel.c"],
                                         [f for f in flags if f != "-shared"]
                                         + ["-fvisibility=hidden", "-c"],
                                         "xhap_kernel", ".o", headers=heads)
        except native.CompileError:
            if flags is native.PORTABLE_FLAGS:
                raise
    raise AssertionError("unreachable")


def build(what: str = "library", sanitize: bool = False) -> Path:
    """Build (or find cached) ``"library"`` (``libxhap.so``), ``"replay"`` (the xhap-replay
    program), ``"operator"`` (the UDP operator, xhap-operator) or ``"fuzz"`` (the bundle
    fuzzer); ``sanitize``: with AddressSanitizer and UBSan."""
    cc, ident = native.compiler_ident()
    kernel = _kernel_object(cc, ident, sanitize)
    flags = SANITIZE if sanitize else PLAIN
    tool = SRC / "tool_csv.c"                # the programs' shared CSV and option helpers
    main = {"library": [], "replay": [SRC / "replay.c", tool],
            "fuzz": [SRC / "fuzz_bundle.c"], "operator": [SRC / "operator.c", tool]}[what]
    sources = [*main, *(SRC / s for s in LIB_SOURCES)]
    # the kernel object is hashed as a header (its bytes are in the key), linked as an input
    extra = ["-shared"] if what == "library" else []
    stem = {"library": "libxhap", "replay": "xhap-replay", "fuzz": "xhap-fuzz",
            "operator": "xhap-operator"}[what]
    out = native.compile_cached(cc, ident, [*sources, kernel], [*flags, *extra],
                                stem + ("-asan" if sanitize else ""),
                                ".so" if what == "library" else "",
                                headers=[SRC / h for h in HEADERS])
    if what != "library" and not os.access(out, os.X_OK):    # whatever the linker left
        out.chmod(0o755)
    return out


class _Error(ctypes.Structure):
    _fields_ = [("code", ctypes.c_int), ("message", ctypes.c_char * 256)]


class _Info(ctypes.Structure):
    _fields_ = [("model", ctypes.c_char * 32), ("output", ctypes.c_char * 16),
                ("base", ctypes.c_char * 16), ("dataset", ctypes.c_char * 64),
                ("window", ctypes.c_int), ("n_params", ctypes.c_int64),
                ("can_prepare", ctypes.c_int), ("bundle_version", ctypes.c_int),
                ("version", ctypes.c_char_p), ("received", ctypes.c_uint64),
                ("estimated", ctypes.c_uint64), ("zeros", ctypes.c_uint64),
                ("rejected", ctypes.c_uint64), ("held", ctypes.c_uint64),
                ("handover_n", ctypes.c_int), ("handover_m", ctypes.c_int)]


_lib = None


def library() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        lib = ctypes.CDLL(str(build("library")))
        P, I = ctypes.c_void_p, ctypes.c_int
        lib.xhap_open.restype = P
        lib.xhap_open.argtypes = [ctypes.c_char_p, ctypes.POINTER(_Error)]
        lib.xhap_open_memory.restype = P
        lib.xhap_open_memory.argtypes = [ctypes.c_char_p, ctypes.c_size_t,
                                         ctypes.POINTER(_Error)]
        lib.xhap_close.argtypes = [P]
        lib.xhap_close.restype = None
        lib.xhap_step.argtypes = [P, P, P, P]
        lib.xhap_step.restype = I
        for f in ("xhap_prepare_next", "xhap_reset"):
            getattr(lib, f).argtypes = [P]
            getattr(lib, f).restype = I
        lib.xhap_info.argtypes = [P, ctypes.POINTER(_Info)]
        lib.xhap_info.restype = I
        lib.xhap_version.restype = ctypes.c_char_p
        lib.xhap_set_max_force.argtypes = [P, ctypes.c_double]
        lib.xhap_set_max_force.restype = I
        lib.xhap_set_handover.argtypes = [P, I, I]
        lib.xhap_set_handover.restype = I
        _lib = lib
    return _lib


class CReceiver:
    """A libxhap receiver: :meth:`step` is ``xhap_step`` (one tick)."""

    def __init__(self, bundle: str | Path | bytes):
        self._lib = library()
        err = _Error()
        if isinstance(bundle, bytes):
            h = self._lib.xhap_open_memory(bundle, len(bundle), ctypes.byref(err))
        else:
            h = self._lib.xhap_open(str(bundle).encode(), ctypes.byref(err))
        if not h:
            raise XhapError(f"libxhap: {err.message.decode(errors='replace')}")
        self._h = h
        self._f = np.zeros(3, np.float64)
        self._o = np.zeros(6, np.float64)
        self._out = np.zeros(3, np.float64)

    def step(self, force, operator_state) -> np.ndarray:
        self._o[:] = operator_state
        fp = None
        if force is not None:
            self._f[:] = force
            fp = self._f.ctypes.data
        rc = self._lib.xhap_step(self._h, fp, self._o.ctypes.data, self._out.ctypes.data)
        if rc:
            raise XhapError(f"libxhap: xhap_step returned {rc}")
        return self._out.astype(np.float32)

    def prepare_next(self) -> bool:
        return self._lib.xhap_prepare_next(self._h) == 1

    def set_max_force(self, newtons: float) -> None:
        if self._lib.xhap_set_max_force(self._h, float(newtons)):
            raise XhapError(f"libxhap: max force must be > 0 and finite, got {newtons}")

    def set_handover(self, n: int | None, m: int = 0) -> None:
        """The hand-over in a burst (``xhap_set_handover``; None: never)."""
        if self._lib.xhap_set_handover(self._h, -1 if n is None else int(n), int(m)):
            raise XhapError(f"libxhap: a hand-over needs n >= 0 (or never) and m >= 0, got "
                            f"{n}, {m}")

    def reset(self) -> None:
        self._lib.xhap_reset(self._h)

    def info(self) -> dict:
        i = _Info()
        self._lib.xhap_info(self._h, ctypes.byref(i))
        out = {k: getattr(i, k) for k, _ in _Info._fields_}
        return {k: v.decode() if isinstance(v, bytes) else v for k, v in out.items()}

    def __del__(self):
        h, self._h = getattr(self, "_h", None), None
        if h:
            try:
                self._lib.xhap_close(h)
            except Exception:  # interpreter shutdown
                pass


def replay(bundle: str | Path, trace_csv: str | Path, *args: str, exe: Path | None = None,
           timeout: float = 600) -> tuple[np.ndarray, dict]:
    """Run ``xhap-replay BUNDLE TRACE *args``: (the rendered forces [T, 3] (float32), its
    latency summary)."""
    exe = exe or build("replay")
    try:
        r = subprocess.run([str(exe), str(bundle), str(trace_csv), *args], capture_output=True,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise XhapError(f"xhap-replay did not finish in {timeout:g} s") from None
    if r.returncode != 0:
        raise XhapError((r.stderr.strip().splitlines() or ["xhap-replay failed"])[-1])
    try:
        if "--summary" in args:
            return np.zeros((0, 3), np.float32), json.loads(r.stdout)
        rows = np.loadtxt(r.stdout.splitlines(), delimiter=",", ndmin=2)
        return rows[:, 2:5].astype(np.float32), json.loads(r.stderr.strip().splitlines()[-1])
    except (ValueError, IndexError):
        raise XhapError("xhap-replay printed something that is not its output") from None
