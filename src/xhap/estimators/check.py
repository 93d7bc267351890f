"""The conformance check every registered receiver passes (scikit-learn's ``check_estimator``
for this package): ``check_receiver(name)`` raises :class:`ReceiverCheckError` naming the
first rule broken. ``tests/test_conformance.py`` runs it over every registered receiver, and
over toys registered in the test (one that passes, ones that break a rule each).

Rules:

1. **shapes and units**: ``predict(force [B, L, 3], operator [B, L, 6])`` gives a finite
   float32 ``[B, 3]`` in newtons: for windows of forces up to F N, estimates stay within
   10 F + 1 N (a receiver off by a unit factor, mN or kN, breaks it);
2. **determinism**: the same windows twice give the same estimates bit for bit, and each row
   does not depend on the others of its batch (to float rounding);
3. **round trip**: a receiver with weights saved and loaded again gives the same estimates;
4. **window**: a receiver bound to a window refuses another (:func:`require_window`), one
   that takes any runs with two;
5. **hyperparameters**: ``get_params()`` of ``clone()`` equals ``get_params()``;
6. **fit**: a fitted receiver's ``fit(split)`` returns itself, fitted (rule 1 afterwards),
   and leaves its hyperparameters as they were.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..errors import XhapError
from ..traces.schema import Trace
from ..windows import Split
from .registry import get
from .spec import require_window


class ReceiverCheckError(AssertionError):
    """A receiver breaks a rule of :mod:`xhap.estimators.check`."""


def toy_split(n: int = 3000, seed: int = 0) -> Split:
    """Three short sessions of smooth contact-like motion (force from a spring on the
    position), two to fit on and one held out: enough to fit a closed form, seconds to make."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    out = []
    for rep in range(3):
        ph = rep * 0.7 + rng.uniform(0, 0.1)
        pos = np.stack([np.sin(2 * np.pi * 1.3 * t + ph), np.cos(2 * np.pi * 0.7 * t),
                        0.2 * np.sin(2 * np.pi * 0.3 * t)], 1) * 0.02
        vel = np.gradient(pos, axis=0) * 1000
        force = np.stack([np.maximum(0, 40 * pos[:, 0]), 25 * pos[:, 1], 0.1 + 0 * t], 1)
        out.append(Trace(t, pos, vel, force, {"activity": "toy", "repetition": rep}))
    return Split(out[:2], out[2:])


def _fail(name: str, rule: str, why: str) -> None:
    raise ReceiverCheckError(f"receiver {name!r} breaks rule {rule}: {why}")


def _windows(L: int, B: int = 64, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = np.cumsum(rng.normal(0, 0.02, (B, L, 3)), axis=1) + rng.uniform(-2, 2, (B, 1, 3))
    o = np.concatenate([rng.normal(0, 0.02, (B, L, 3)), rng.normal(0, 0.05, (B, L, 3))], 2)
    return f.astype(np.float32), o.astype(np.float32)


def check_receiver(name: str, window: int = 20, split: Split | None = None) -> None:
    """Run every rule on the registered receiver ``name`` (built fresh: fitted on ``split``,
    default :func:`toy_split`, when it is fitted; as built when learned)."""
    spec = get(name)
    est = spec.build(window)
    if spec.kind == "fitted":
        params = est.get_params()
        got = est.fit(split or toy_split())
        if got is not est:
            _fail(name, "6", "fit(split) must return the receiver itself")
        if est.get_params() != params:
            _fail(name, "6", f"fit changed its hyperparameters {params} -> {est.get_params()}")
    L = window if getattr(est, "window", None) is None else int(est.window)
    f, o = _windows(L)
    y = est.predict(f, o)
    y = np.asarray(y)
    if y.shape != (f.shape[0], 3) or y.dtype != np.float32:
        _fail(name, "1", f"predict gave {y.dtype} {y.shape}, not float32 {(f.shape[0], 3)}")
    if not np.isfinite(y).all():
        _fail(name, "1", "predict gave a non-finite estimate")
    fmax = float(np.abs(f).max())
    if float(np.abs(y).max()) > 10 * fmax + 1.0:
        _fail(name, "1", f"estimates up to {np.abs(y).max():.3g} N from forces up to "
                         f"{fmax:.3g} N: not newtons")
    if not np.array_equal(np.asarray(est.predict(f, o)), y):
        _fail(name, "2", "the same windows twice gave different estimates")
    alone = np.concatenate([np.asarray(est.predict(f[i:i + 1], o[i:i + 1])) for i in (0, 7)])
    if not np.allclose(alone, y[[0, 7]], rtol=1e-4, atol=1e-5):
        _fail(name, "2", "a row's estimate depends on the other rows of its batch")
    if spec.has_weights:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / f"{name}.safetensors"
            spec.save(est, path, {"check": True})
            back = spec.load(path)
            if not np.array_equal(np.asarray(back.predict(f, o)), y):
                _fail(name, "3", "saved and loaded again, it estimates otherwise")
    if getattr(est, "window", None):
        try:
            require_window(est, L + 1)
        except XhapError:
            pass
        else:
            _fail(name, "4", f"bound to window {L}, it accepted window {L + 1}")
    else:
        f2, o2 = _windows(L + 5)
        if np.asarray(est.predict(f2, o2)).shape != (f2.shape[0], 3):
            _fail(name, "4", "takes any window, but not a longer one")
    if hasattr(est, "get_params"):
        try:
            twin = est.clone()
        except ValueError as exc:
            _fail(name, "5", f"cannot clone: {exc}")
        if twin.get_params() != est.get_params():
            _fail(name, "5", f"clone has {twin.get_params()}, not {est.get_params()}")
    else:
        _fail(name, "5", "no get_params() / clone()")
