"""A learned receiver as a correction on a classical one (train.base), rollout-step weights,
and the selection guard: a zeroed correction *is* the base receiver, and training never keeps a
model worse on the selection split than where it started."""

import numpy as np
import pytest
import torch

from xhap.config import Config
from xhap.errors import XhapError
from xhap.estimators import get
from xhap.estimators import weights as W
from xhap.estimators.base import zero_correction
from xhap.estimators.classical import Ridge
from xhap.traces.schema import Trace
from xhap.training import composite_loss, train
from xhap.training import start as S
from xhap.training.loss import horizon_weights
from xhap.windows import Split, WindowSet


def _traces(n=2500, reps=3, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    out = []
    for rep in range(reps):
        pos = np.cumsum(rng.normal(0, 2e-4, (n, 3)), 0)
        vel = np.gradient(pos, axis=0) * 1000
        force = np.stack([np.maximum(0, 60 * pos[:, 0]), 30 * pos[:, 1] - 2 * vel[:, 2],
                          0.3 + 0 * t], 1) + rng.normal(0, 0.002, (n, 3))
        out.append(Trace(t, pos, vel, force, {"activity": "toy", "repetition": rep}))
    return out


def _cfg(**kw):
    base = {"data.window": 8, "train.windows_per_epoch": 512, "train.batch_size": 64,
            "train.val_windows": 400, "train.horizon": 3, "train.epochs": 1}
    base.update(kw)
    return Config().replace(**base)


def _ridge(traces, L):
    ws = WindowSet(traces, L, 1)
    xt, xo, y = ws.gather(np.arange(len(ws)))
    return Ridge(L).fit_arrays(xt, xo, y[:, 0]), (xt, xo, y[:, 0])


@pytest.mark.slow
@pytest.mark.parametrize("model", ["xhap", "tcn", "convlstmtran"])
def test_zeroed_correction_is_exactly_the_base_receiver(model):
    tr = _traces()
    ridge, (xt, xo, _) = _ridge(tr, 8)
    m, _ = get(model).module(8, "delta", "ridge")
    m.anchor.set_ridge(ridge)
    zero_correction(m).eval()
    with torch.no_grad():
        got = m(torch.from_numpy(xt), torch.from_numpy(xo)).numpy()
    np.testing.assert_allclose(got, ridge.predict(xt, xo), rtol=0, atol=2e-6)
    z, _ = get(model).module(8, "delta", "zoh")
    zero_correction(z).eval()
    with torch.no_grad():
        hold = z(torch.from_numpy(xt), torch.from_numpy(xo)).numpy()
    np.testing.assert_array_equal(hold, xt[:, -1])


def test_ridge_based_weights_round_trip(tmp_path):
    tr = _traces()
    ridge, (xt, xo, _) = _ridge(tr, 8)
    spec = get("xhap")
    m, _ = spec.module(8, "delta", "ridge")
    m.anchor.set_ridge(ridge)
    est = spec.build(8)
    est.module = m.eval()
    p = spec.save(est, tmp_path / "xhap.safetensors", {})
    back = spec.load(p)
    assert back.manifest["base"] == "ridge" and back.module.base == "ridge"
    np.testing.assert_array_equal(back.predict(xt[:50], xo[:50]), est.predict(xt[:50], xo[:50]))
    # a manifest that pairs an absolute output with a ridge base is refused
    man = W.read(p)[1]
    W.save(tmp_path / "bad.safetensors", W.read(p)[0], {**man, "output": "absolute"})
    with pytest.raises(XhapError, match="base"):
        spec.load(tmp_path / "bad.safetensors")


def test_auto_base_takes_the_better_receiver_on_the_selection_split():
    tr = _traces()
    split = Split(tr[:2], tr[2:])
    cfg = _cfg(**{"train.base": "auto"})
    val = WindowSet(split.val, 8, 1)
    idx = np.arange(len(val))
    base, ridge, rec = S.choose_base(split, cfg, val, idx)
    xt, xo, y = val.gather(idx)
    r2, _ = _ridge(split.train, 8)
    naive = {"zoh": float(((xt[:, -1] - y[:, 0]) ** 2).mean()),
             "ridge": float(((r2.predict(xt, xo) - y[:, 0]) ** 2).mean())}
    assert base == min(naive, key=naive.get)
    for k in naive:
        assert rec["selection_score"][k] == pytest.approx(naive[k], rel=1e-5)
    assert (ridge is not None) == (base == "ridge")
    with pytest.raises(XhapError, match="absolute"):
        S.choose_base(split, _cfg(**{"train.output": "absolute", "train.base": "ridge"}),
                      val, idx)
    with pytest.raises(XhapError, match="needs a base"):
        S.choose_base(split, _cfg(**{"train.base": "none"}), val, idx)


@pytest.mark.slow
def test_a_wrecked_run_keeps_the_base_receiver(tmp_path):
    """lr 0.9 ruins the correction in one epoch: the kept model is the start (epoch -1), i.e.
    exactly ridge on the selection windows."""
    tr = _traces()
    split = Split(tr[:2], tr[2:])
    cfg = _cfg(**{"train.base": "ridge", "train.lr": 0.9, "train.grad_clip": 0.0})
    r = train("tcn", split, cfg, tmp_path, progress=False)
    assert r.best_epoch == -1 and r.history[0]["val_mse"] > r.best_val_mse
    est = get("tcn").load(tmp_path / "best.safetensors")
    assert est.manifest["start"]["base"] == "ridge" and est.manifest["epoch"] == -1
    val = WindowSet(split.val, 8, 1)
    xt, xo, y = val.gather(np.arange(len(val)))
    ridge, _ = _ridge(split.train, 8)
    np.testing.assert_allclose(est.predict(xt, xo), ridge.predict(xt, xo), atol=2e-6)


def test_horizon_weights_and_weighted_loss():
    w = horizon_weights(4, 0.5)
    assert float(w.sum()) == pytest.approx(1.0)
    assert np.allclose(w[1:].numpy() / w[:-1].numpy(), 0.5)
    pred, true = torch.randn(5, 4, 3), torch.randn(5, 4, 3)
    even = composite_loss(pred, true, 1.0, 0.0, step_weights=horizon_weights(4, 1.0))
    assert float(even) == pytest.approx(float(composite_loss(pred, true, 1.0, 0.0)), rel=1e-6)
    by_step = ((pred - true) ** 2).mean(dim=(0, 2)).numpy()
    got = composite_loss(pred, true, 1.0, 0.0, step_weights=w)
    assert float(got) == pytest.approx(float((by_step * w.numpy()).sum()), rel=1e-6)


def test_output_and_base_must_fit_and_resume_keeps_the_recipe(tmp_path):
    from xhap.errors import ConfigError

    with pytest.raises(ConfigError, match="base"):
        Config().replace(**{"train.output": "absolute", "train.base": "zoh"})
    with pytest.raises(ConfigError, match="needs a base"):
        Config().replace(**{"train.output": "delta", "train.base": "none"})
    tr = _traces()
    split = Split(tr[:2], tr[2:])
    train("tcn", split, _cfg(**{"train.base": "zoh"}), tmp_path, progress=False)
    with pytest.raises(XhapError, match="train.horizon"):
        train("tcn", split, _cfg(**{"train.base": "zoh", "train.horizon": 1}), tmp_path,
              resume=True, progress=False)
