"""A native (C) xHAP kernel for the 1 kHz loop, behind the usual ``predict`` interface.

The kernel (``xhap_kernel.c``, beside this file) is the xHAP forward pass for one window,
written for latency at batch 1 on one core; see its header for the restructuring. It is compiled
on first use with the system C compiler (``$CC``, else ``cc``) for this machine
(``-O3 -march=native``, or portable flags if the compiler refuses those), and the shared
library is cached under ``$XHAP_CACHE/native`` (default ``~/.cache/xhap/native``), keyed by
the source, the flags, the compiler and the CPU, so a later process loads it without
compiling. Without a compiler, :func:`available` is False and
:class:`NativeXHap` raises a one-line :class:`~xhap.errors.XhapError`; the ONNX backend is the
portable fallback.

    est = NativeXHap.from_estimator(load("xhap"))
    est.predict(force [B, L, 3], operator [B, L, 6])  ->  [B, 3]   (newtons, like the others)
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ...errors import XhapError, warn
from ...io import atomic_path, cache_home, stamp_ok, write_stamp

# XHAP_NATIVE_SOURCE: compile another kernel source (developers, and the test that a broken
# kernel fails the native tests instead of skipping them)
SOURCE = Path(os.environ.get("XHAP_NATIVE_SOURCE") or Path(__file__).with_name("xhap_kernel.c"))
# -fassociative-math & co. let gcc vectorise the dot products (reductions); no -ffinite-math:
# the softmax starts from -inf
PORTABLE_FLAGS = ["-O3", "-fno-math-errno", "-fno-trapping-math", "-fno-signed-zeros",
                  "-fassociative-math", "-fPIC", "-shared", "-std=c11"]


def native_flags() -> list[str]:
    """The portable flags plus tuning for this CPU (AVX-512 where it has it)."""
    tune = ["-march=native"]
    if platform.machine().lower() in ("x86_64", "amd64"):
        tune.append("-mprefer-vector-width=512")
    return [*PORTABLE_FLAGS[:1], *tune, *PORTABLE_FLAGS[1:]]


def cpu_id() -> str:
    """What a -march=native build depends on: a cache shared by two machines (an NFS home)
    must not hand one's AVX-512 build to the other."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            lines = [ln for ln in fh if ln.startswith(("model name", "flags", "Features"))]
        return "".join(sorted(set(lines)))
    except OSError:
        return platform.processor()


L_MAX = 256

_lib = None


def _compiler() -> str | None:
    cc = os.environ.get("CC") or "cc"
    return shutil.which(cc)


def cache_dir() -> Path:
    return cache_home() / "native"


def has_compiler() -> bool:
    """Whether a C compiler is on this machine (the only reason to skip native tests)."""
    return _compiler() is not None


def available() -> bool:
    """True when the kernel is built or a C compiler is there to build it; False also when
    the build fails (``auto`` then falls back to torch; :func:`library` says why)."""
    try:
        library()
        return True
    except XhapError:
        return False


class CompileError(XhapError):
    """The compiler ran and refused the source or the flags."""


def build(flags: list[str] | None = None, force: bool = False) -> Path:
    """Compile the kernel (atomically) into the cache unless an identical build is there.
    Default flags: :func:`native_flags`, falling back to the portable ones if the compiler
    refuses them."""
    cc, ident = compiler_ident()
    if flags is not None:
        return _build(cc, ident, list(flags), force)
    try:
        return _build(cc, ident, native_flags(), force)
    except CompileError:
        return _build(cc, ident, PORTABLE_FLAGS, force)


def _build(cc: str, ident: str, flags: list[str], force: bool) -> Path:
    return compile_cached(cc, ident, [SOURCE], flags, "xhap_kernel", ".so", force,
                          [SOURCE.with_name("xhap_kernel.h")])


def compile_cached(cc: str, ident: str, sources: list[Path], flags: list[str], stem: str,
                   suffix: str, force: bool = False, headers: list[Path] = ()) -> Path:
    """Compile ``sources`` with ``flags`` into ``cache_dir()/STEM-KEY.SUFFIX`` (atomically,
    stamped) unless an identical build is there; the key covers each source's and header's
    name, length and bytes (a header that does not exist is left out: a developer's kernel
    elsewhere, ``XHAP_NATIVE_SOURCE``), the flags, the compiler's path and version, and the
    CPU."""
    h = hashlib.sha256()
    for p in [*sources, *(x for x in headers if x.exists())]:
        raw = p.read_bytes()
        h.update(f"{p.name}\0{len(raw)}\0".encode() + raw)
    for part in (*flags, cc, ident, platform.machine(), cpu_id()):
        h.update(part.encode() + b"\0")
    key = h.hexdigest()[:16]
    out = cache_dir() / f"{stem}-{key}{suffix}"
    if out.exists() and not force:
        if stamp_ok(out):                          # the stamp is written after the library
            return out
        warn(f"{out}: the cached native build is truncated or altered; rebuilding it")
    with atomic_path(out, suffix=suffix) as tmp:
        try:
            res = subprocess.run([cc, *flags, "-o", str(tmp), *map(str, sources), "-lm"],
                                 capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.SubprocessError) as exc:
            raise CompileError(f"compiling {stem} failed: {exc}") from None
        if res.returncode != 0:
            first = (res.stderr.strip().splitlines() or ["(no message)"])[0]
            raise CompileError(f"compiling {stem} failed: {first}")
    write_stamp(out)
    return out


def compiler_ident() -> tuple[str, str]:
    """(the C compiler's path, its --version), or a one-line error without one."""
    cc = _compiler()
    if cc is None:
        raise XhapError("the native backend needs a C compiler (cc or $CC); "
                        "use the onnx backend instead")
    try:
        ident = subprocess.run([cc, "--version"], capture_output=True, text=True,
                               timeout=30).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise XhapError(f"C compiler {cc} does not run: {exc}") from None
    return cc, ident


def load_library(path: str | Path) -> ctypes.CDLL:
    """The compiled kernel at ``path`` with its function signatures set."""
    # PyDLL keeps the GIL over the call: giving it up for tens of microseconds would let
    # another thread take it for a whole switch interval (5 ms) before we get it back
    lib = ctypes.PyDLL(str(path))
    P, I = ctypes.c_void_p, ctypes.c_int
    lib.xhapk_create.restype = P
    lib.xhapk_create.argtypes = [P, P]
    lib.xhapk_destroy.restype = None
    lib.xhapk_destroy.argtypes = [P]
    lib.xhapk_forward.restype = I
    lib.xhapk_forward.argtypes = [P, P, P, I, P]
    lib.xhapk_forward_batch.restype = I
    lib.xhapk_forward_batch.argtypes = [P, P, P, I, I, P]
    lib.xhapk_prepare.restype = I
    lib.xhapk_prepare.argtypes = [P, P, P, I]
    lib.xhapk_finish.restype = I
    lib.xhapk_finish.argtypes = [P, P, P]
    lib.xhapk_time.restype = I
    lib.xhapk_time.argtypes = [P, P, P, I, I, P]
    lib.xhapk_has_avx512.restype = I
    return lib


def library() -> ctypes.CDLL:
    """The kernel built for this machine (built on first use, then cached)."""
    global _lib
    if _lib is None:
        _lib = load_library(build())
    return _lib


# the order xhapk_create reads them in (see xhap_kernel.c)
PARAM_ORDER = (
    "force_mean", "force_std", "op_mean", "op_std",
    *(f"core.gru_{g}.{k}_l0" for g in ("top", "op")
      for k in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")),
    *(f"core.w_{p}.{k}" for p in "qkvo" for k in ("weight", "bias")),
    "core.head.0.weight", "core.head.0.bias", "core.head.2.weight", "core.head.2.bias",
)


def _poison(out: np.ndarray, force: np.ndarray, operator: np.ndarray) -> np.ndarray:
    """NaN in the rows whose window is not finite, as the torch model gives: the kernel's SIMD
    exp clamps its argument, which turns a NaN into a finite value, and a caller's "not finite
    -> hold" guard (the Restorer's) must still see it."""
    bad = ~(np.isfinite(force).all(axis=(1, 2)) & np.isfinite(operator).all(axis=(1, 2)))
    if bad.any():
        out[bad] = np.nan
    return out


class NativeXHap:
    """xHAP through the C kernel: ``predict(force [B, L, 3], operator [B, L, 6]) -> [B, 3]``,
    physical units, one window at a time on the calling thread. The kernel keeps its scratch
    and the prepared state inside the object: use one object per thread."""

    def __init__(self, state: dict, cfg, window: int, name: str = "xhap", lib=None,
                 manifest: dict | None = None):
        self._lib = lib or library()
        try:
            flat = np.concatenate([np.asarray(state[k], np.float32).ravel()
                                   for k in PARAM_ORDER])
        except KeyError as exc:
            raise XhapError(f"native kernel: weights lack tensor {exc}") from None
        self.window, self.name, self.cfg = int(window), name, cfg
        if not 1 <= self.window <= L_MAX:
            raise XhapError(f"native kernel: window must be 1..{L_MAX}, got {self.window}")
        self._dt, self._dop = cfg.d_top, cfg.d_op
        dims = np.array([cfg.d_top, cfg.d_op, cfg.d_model, cfg.n_heads, cfg.d_hidden, L_MAX],
                        np.int32)
        h = self._lib.xhapk_create(flat.ctypes.data, dims.ctypes.data)
        if not h:
            raise XhapError("native kernel: unsupported dimensions or out of memory")
        self._h = h
        self.ticket = 0          # bumped by every call that overwrites the prepared state
        self.manifest = manifest or {}
        self.n_params = sum(int(np.asarray(state[k]).size) for k in PARAM_ORDER[4:]) + sum(
            int(np.asarray(state[k]).size) for k in ("anchor.W", "anchor.b") if k in state)
        # a delta model (docs/estimators.md, output parametrisation): the kernel returns
        # c * force_std + force_mean; the estimate is f[t-1] + c * delta_std, i.e.
        # f[t-1] + (out - force_mean) * (delta_std / force_std), three multiply-adds here
        self._delta = None
        if "delta_std" in state:
            a = np.asarray(state["delta_std"], np.float32) / np.asarray(state["force_std"],
                                                                        np.float32)
            self._delta = (a, -np.asarray(state["force_mean"], np.float32) * a)
        # a ridge-based model (train.base = "ridge"): the estimate adds the kernel's delta to
        # the ridge receiver instead of f[t-1]; ridge is linear, so prepare() sums every term
        # but the newest operator state's and finish() adds that one
        self._ridge = None
        if "anchor.W" in state:
            self._ridge = tuple(np.asarray(state[f"anchor.{k}"], np.float64)
                                for k in ("mean", "std", "W", "b"))
        self._last = None
        self._prepared_finite = True

    def _ridge_window(self, L: int) -> None:
        if self._ridge is not None and self._ridge[0].size != 9 * L + 3:
            raise XhapError(f"native kernel: the ridge base takes windows of "
                            f"{(self._ridge[0].size - 3) // 9}, got {L}")

    def _anchor(self, f: np.ndarray, o: np.ndarray) -> np.ndarray:
        """What the delta is added to for windows f [B, L, 3], o [B, L, 6]: f[t-1] or ridge."""
        if self._ridge is None:
            return f[:, -1]
        self._ridge_window(f.shape[1])
        mean, std, W, b = self._ridge
        f64, last = f.astype(np.float64), f[:, -1].astype(np.float64)
        x = np.concatenate([(f64 - last[:, None]).reshape(len(f), -1), last,
                            o.reshape(len(o), -1).astype(np.float64)], axis=1)
        return (last + ((x - mean) / std) @ W + b).astype(np.float32)

    @classmethod
    def from_estimator(cls, est, lib=None) -> NativeXHap:
        """From a loaded xhap :class:`~xhap.estimators.base.TorchEstimator` (``lib``: a
        kernel from :func:`load_library`, default the one built for this machine)."""
        core = getattr(getattr(est, "module", None), "core", None)
        if core is None or type(core).__name__ != "XHap":
            raise XhapError("the native kernel implements xhap only")
        state = {k: v.detach().cpu().numpy() for k, v in est.module.state_dict().items()}
        return cls(state, core.cfg, est.window, getattr(est, "name", "xhap"), lib,
                   getattr(est, "manifest", {}))

    def _check(self, a: np.ndarray, d: int, what: str) -> np.ndarray:
        a = np.ascontiguousarray(a, np.float32)
        if a.ndim != 3 or a.shape[2] != d or not 1 <= a.shape[1] <= L_MAX:
            raise XhapError(f"native kernel: {what} must be [B, L<={L_MAX}, {d}], "
                            f"got {list(a.shape)}")
        return a

    def predict(self, force: np.ndarray, operator: np.ndarray) -> np.ndarray:
        if (type(force) is np.ndarray and force.dtype == np.float32 and force.shape[0] == 1
                and force.flags.c_contiguous and operator.dtype == np.float32
                and operator.flags.c_contiguous and force.ndim == 3 and operator.ndim == 3
                and force.shape[2] == self._dt and operator.shape[2] == self._dop
                and operator.shape[:2] == force.shape[:2] and 1 <= force.shape[1] <= L_MAX):
            # the 1 kHz path: one window, no conversions
            self.ticket += 1
            out = np.empty((1, self._dt), np.float32)
            self._lib.xhapk_forward(self._h, force.ctypes.data, operator.ctypes.data,
                                   force.shape[1], out.ctypes.data)
            return _poison(self._undelta(out, self._anchor(force, operator)), force, operator)
        f = self._check(force, self._dt, "force")
        o = self._check(operator, self._dop, "operator")
        if f.shape[:2] != o.shape[:2]:
            raise XhapError(f"native kernel: force {list(f.shape)} and operator "
                            f"{list(o.shape)} differ in batch or window")
        out = np.empty((f.shape[0], self._dt), np.float32)
        self.ticket += 1
        if f.shape[0] and self._lib.xhapk_forward_batch(self._h, f.ctypes.data, o.ctypes.data,
                                                       f.shape[0], f.shape[1], out.ctypes.data):
            raise XhapError("native kernel: window out of range")
        return _poison(self._undelta(out, self._anchor(f, o)), f, o)

    # -- split forward for the 1 kHz loop: prepare in the slack, finish at the deadline --------

    def prepare(self, force: np.ndarray, operator_prefix: np.ndarray) -> int:
        """Run everything that does not need the newest operator state: ``force`` [L, 3]
        (t-L .. t-1), ``operator_prefix`` [L-1, 6] (t-L+1 .. t-1). Returns a ticket: the
        prepared state is this one while ``self.ticket`` still equals it (a later ``prepare``
        or ``predict`` on this object replaces it)."""
        f = np.ascontiguousarray(force, np.float32)
        o = np.ascontiguousarray(operator_prefix, np.float32)
        L = f.shape[0] if f.ndim == 2 else -1
        if (f.ndim != 2 or f.shape[1] != self._dt or not 1 <= L <= L_MAX or o.ndim != 2
                or o.shape != (L - 1, self._dop)):
            raise XhapError(f"native kernel: prepare needs force [L, {self._dt}] and operator "
                            f"[L-1, {self._dop}], got {list(f.shape)} and {list(o.shape)}")
        self._ridge_window(L)
        self._lib.xhapk_prepare(self._h, f.ctypes.data, o.ctypes.data, L)
        self._prepared_finite = bool(np.isfinite(f).all() and np.isfinite(o).all())
        self._last = f[-1].copy()
        if self._ridge is not None:         # every ridge term but the newest state's
            mean, std, W, b = self._ridge
            last = f[-1].astype(np.float64)
            x = np.concatenate([(f.astype(np.float64) - last).ravel(), last,
                                o.astype(np.float64).ravel()])
            k = x.size
            self._last = last + ((x - mean[:k]) / std[:k]) @ W[:k] + b
        self.ticket += 1
        return self.ticket

    def finish(self, operator_state: np.ndarray) -> np.ndarray:
        """The estimate [3] from the prepared window and the newest operator state [6]; equal
        to ``predict`` on the whole window (same arithmetic)."""
        o = operator_state
        if not (type(o) is np.ndarray and o.dtype == np.float32 and o.flags.c_contiguous
                and o.shape == (self._dop,)):
            o = np.ascontiguousarray(o, np.float32)
            if o.shape != (self._dop,):
                raise XhapError(f"native kernel: finish needs an operator state [{self._dop}], "
                                f"got {list(o.shape)}")
        out = np.empty(self._dt, np.float32)
        if self._lib.xhapk_finish(self._h, o.ctypes.data, out.ctypes.data):
            raise XhapError("native kernel: finish called before prepare")
        last = self._last
        if self._ridge is not None:
            mean, std, W, _ = self._ridge
            last = (last + ((o.astype(np.float64) - mean[-6:]) / std[-6:]) @ W[-6:]).astype(
                np.float32)
        out = self._undelta(out, last)
        if not (self._prepared_finite and np.isfinite(o).all()):
            out[:] = np.nan                     # as torch: see _poison
        return out

    def _undelta(self, out: np.ndarray, last: np.ndarray) -> np.ndarray:
        """The kernel's output as the estimate: unchanged for an absolute model, else (in
        place) base + (out - force_mean) * delta_std / force_std, the base being ``last``:
        f[t-1] (zoh) or the ridge receiver's estimate."""
        if self._delta is not None:            # a delta model: zoh or ridge base
            out *= self._delta[0]
            out += self._delta[1]
            out += last
        return out

    def kernel_times_ns(self, force: np.ndarray, operator: np.ndarray, calls: int) -> np.ndarray:
        """Per-call kernel time (ns) measured inside C over ``calls`` calls on one window."""
        f = self._check(force, self._dt, "force")[:1]
        o = self._check(operator, self._dop, "operator")[:1]
        ns = np.empty(calls, np.float64)
        self.ticket += 1
        self._lib.xhapk_time(self._h, f.ctypes.data, o.ctypes.data, f.shape[1], calls,
                            ns.ctypes.data)
        return ns

    def num_params(self) -> int:
        return self.n_params

    def __del__(self):
        h, self._h = getattr(self, "_h", None), None
        if h:
            try:
                self._lib.xhapk_destroy(h)
            except Exception:  # interpreter shutdown: the library may be gone already
                pass


def has_avx512() -> bool:
    """Whether the kernel built for this machine uses its AVX-512 path."""
    return bool(library().xhapk_has_avx512())
