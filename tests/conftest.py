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
