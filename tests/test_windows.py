"""Windows against a naive loop; splits; normalisation; the default dataset."""

import numpy as np
import pytest

from xhap.config import Config
from xhap.estimators import Normalizer
from xhap.features import force_jerk, force_rate, per_activity
from xhap.traces.schema import Trace
from xhap.windows import WindowSet, prepare, window_views


def _toy(n=50, rep=0, activity="rb_tap", seed=0):
    rng = np.random.default_rng(seed)
    return Trace(np.arange(n) / 1000.0, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                 rng.normal(size=(n, 3)), {"activity": activity, "repetition": rep})


@pytest.mark.parametrize("L,H", [(1, 1), (5, 1), (7, 3)])
def test_window_views_equal_naive_loop(L, H):
    tr = _toy()
    xt, xo, y = window_views(tr.force, tr.operator, L, H)
    op = tr.operator
    for k in range(xt.shape[0]):
        t = L + k
        assert np.array_equal(xt[k], tr.force[t - L:t])
        assert np.array_equal(xo[k], op[t - L + 1:t + H])
        assert np.array_equal(y[k], tr.force[t:t + H])
    assert xt.shape[0] == len(tr) - L - H + 1


def test_windowset_gather_matches_views():
    trs = [_toy(40, seed=1), _toy(60, seed=2)]
    ws = WindowSet(trs, L=6, H=2)
    assert len(ws) == (40 - 7) + (60 - 7)
    idx = np.array([0, 5, 33, 34, 70])
    xt, xo, y = ws.gather(idx)
    for b, i in enumerate(idx):
        s, k = ws.session[i], ws.local[i]
        vt, vo, vy = window_views(trs[s].force, trs[s].operator, 6, 2)
        assert np.allclose(xt[b], vt[k]) and np.allclose(xo[b], vo[k]) and np.allclose(y[b], vy[k])
    ds = ws.torch_dataset()
    a, b, c = ds[5]
    assert tuple(a.shape) == (6, 3) and tuple(b.shape) == (7, 6) and tuple(c.shape) == (2, 3)


def test_split_by_repetition_is_disjoint_and_trims():
    cfg = Config().replace(**{"data.trim_head": 5, "data.trim_tail": 3})
    trs = [_toy(50, rep=r, activity=a) for a in ("rb_tap", "dyn_push") for r in range(3)]
    sp = prepare(trs, cfg.data.trim_head, cfg.data.trim_tail, cfg.data.val_repetitions)
    assert {t.meta["repetition"] for t in sp.val} == {2}
    assert {t.meta["repetition"] for t in sp.train} == {0, 1}
    assert all(len(t) == 42 for t in sp.train + sp.val)
    # no session contributes to both sides
    ids = lambda ts: {(t.activity, t.meta["repetition"]) for t in ts}  # noqa: E731
    assert not ids(sp.train) & ids(sp.val)


def test_normalizer_uses_training_split_only(tmp_path):
    """Training normalises with the training split's statistics alone: a validation session
    with a 100 N outlier changes nothing in the trained module's normaliser."""
    from xhap.training import train
    from xhap.windows import Split

    train_tr = [_toy(300, seed=1), _toy(300, seed=2)]
    outlier = Trace(np.arange(300) / 1e3, np.zeros((300, 3)), np.zeros((300, 3)),
                    np.full((300, 3), 100.0), {"activity": "rb_tap"})
    cfg = Config().replace(**{"data.window": 5, "train.epochs": 1, "train.windows_per_epoch": 64,
                              "train.val_windows": 32, "train.batch_size": 32,
                              "train.horizon": 1})
    r = train("tcn", Split(train_tr, [outlier]), cfg, tmp_path, progress=False)
    from xhap.estimators import get

    module = get("tcn").load(r.out_dir / "best.safetensors").module
    ref = Normalizer.fit(train_tr)
    both = Normalizer.fit(train_tr + [outlier])
    assert np.allclose(module.force_mean.numpy(), ref.force_mean, atol=1e-6)
    assert np.allclose(module.force_std.numpy(), ref.force_std, atol=1e-6)
    assert not np.allclose(module.force_mean.numpy(), both.force_mean, atol=1.0)
    assert Normalizer.from_dict(ref.to_dict()).force_std.tolist() == ref.force_std.tolist()


def test_features():
    f = np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [6, 0, 0]])
    assert force_rate(f)[:, 0].tolist() == [1, 2, 3]
    assert force_jerk(f)[:, 0].tolist() == [1, 1]
    s = per_activity([_toy(20, activity="a"), _toy(20, activity="b")])
    assert set(s) == {"a", "b"} and s["a"]["samples"] == 20


def test_default_dataset_cached_and_identical(tmp_path):
    from xhap.traces.dataset import default_dataset

    cfg = Config().replace(**{"data.activities": ["rb_tap", "dyn_tap"], "data.repetitions": 2,
                              "data.val_repetitions": [1], "data.test_repetitions": [],
                              "data.duration_s": 8.0,
                              "data.cache_dir": str(tmp_path)})
    a = default_dataset(cfg)
    files = sorted(p.stat().st_mtime_ns for p in tmp_path.rglob("*.npz"))
    b = default_dataset(cfg)
    assert len(a) == 4 and all(np.array_equal(x.force, y.force) for x, y in zip(a, b))
    assert sorted(p.stat().st_mtime_ns for p in tmp_path.rglob("*.npz")) == files  # reused
    c = default_dataset(cfg.replace(**{"data.cache_dir": str(tmp_path / "other")}))
    assert all(np.array_equal(x.force, y.force) for x, y in zip(a, c))
