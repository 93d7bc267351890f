import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # one worker per core (pytest -n auto): each worker's torch, BLAS and the processes it
    # starts get one thread, or the workers would oversubscribe the cores. Set before numpy
    # is imported, so that a worker and the pools it starts use the same BLAS threads (the
    # same sums, bit for bit)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402
import pytest

# keep the default-dataset cache of the test session out of the user's home
os.environ.setdefault("XHAP_CACHE", os.path.join(os.path.dirname(__file__), "..", ".cache-test"))


@pytest.fixture(scope="session")
def short_sessions():
    """One 20 s simulated session per activity (repetition 0, seed 7)."""
    from xhap.traces.dataset import _one
    from xhap.traces.schema import ACTIVITIES

    return {a: _one((a, 0, 7, 20.0)) for a in ACTIVITIES}


DEV = {"onnxruntime", "onnx", "distributed", "hypothesis", "sionna"}


def need(module: str):
    """Import a [dev] dependency. Outside CI a missing one skips the test; in CI (CI=true) it
    is a failure: a broken install must not pass as skips."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes") and module in DEV:
            pytest.fail(f"[dev] dependency {module} is missing in CI: {exc}")
        pytest.skip(f"{module} is not installed")


def last_force_loop(segments, lost_steps, steps, L, thresholds, mode, gain=1.0):
    """Algorithm 2, one step at a time, for a receiver that renders ``gain`` x the last value
    in its buffer (zoh: 1, halfhold: 0.5), over a run of ``steps`` that cycles through the
    sessions (each pass through a session a fresh connection: empty buffer). The buffer's last
    value is the force received just before, or what the loss just before pushed (its
    estimate; 0 in paper mode when it missed T, or before the buffer filled). A loss is
    restored iff the buffer has filled (a sample received at local index >= L-1) and
    mean_c |estimate - truth| <= T. Returns the unrestored losses per threshold."""
    lost = set(np.asarray(lost_steps).tolist())
    T = np.asarray(thresholds, np.float64)
    fails = np.zeros(T.size, np.int64)
    t = 0
    while True:
        for f, _ in segments:
            f = np.asarray(f, np.float64)
            pushed, filled = None, False        # None: the sample before was received
            for k in range(len(f)):
                if t == steps:
                    return fails
                t += 1
                if t - 1 not in lost:
                    pushed, filled = None, filled or k >= L - 1
                elif not filled:
                    fails += 1
                    pushed = np.zeros((T.size, 3))
                else:
                    last = np.tile(f[k - 1], (T.size, 1)) if pushed is None else pushed
                    est = gain * last
                    ok = np.abs(est - f[k]).mean(axis=1) <= T
                    fails += ~ok
                    pushed = est if mode == "deployable" else np.where(ok[:, None], est, 0.0)
