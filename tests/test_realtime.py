"""The streaming restorer equals the offline deployable mode on a whole trace."""

import numpy as np

from xhap.estimators import load, window_of
from xhap.realtime import Restorer
from xhap.restoration import restore_loop


def test_streaming_equals_offline_deployable():
    from xhap.traces.dataset import _one

    tr = _one(("rb_tap", 0, 11, 6.0)).slice(1000, 4000)
    f, o = tr.force.astype(np.float32), tr.operator.astype(np.float32)
    rng = np.random.default_rng(0)
    lost = rng.random(len(f)) < 0.08
    lost[:5] = True
    lost[500:512] = True                       # a burst
    for name in ("zoh", "tcn"):
        est = load(name)
        L = window_of(est, 20)
        ref = restore_loop(f, o, lost, est, L, 0.1, "deployable").stream
        r = Restorer(est, L)
        got = np.array([r.step(None if lost[i] else f[i], o[i]) for i in range(len(f))])
        assert np.allclose(got, ref, atol=1e-6)
        assert r.received == (~lost).sum() and r.estimated + r.zeros == lost.sum()
