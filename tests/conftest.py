import os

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
