"""Loss, teacher-forcing schedule, rollout, exact resume and a tiny training run."""

import numpy as np
import pytest
import torch

from xhap.config import Config
from xhap.estimators import get
from xhap.estimators import weights as W
from xhap.traces.schema import Trace
from xhap.training import composite_loss, teacher_forcing_prob, train
from xhap.training.train import rollout
from xhap.windows import Split


def test_composite_loss_by_hand():
    pred = torch.tensor([[[1.1, 0.0, -0.5]], [[0.0, 0.02, 0.2]]])
    true = torch.tensor([[[1.0, 0.005, -0.4]], [[0.0, 0.01, 0.25]]])
    d = (pred - true).numpy().ravel()
    t = true.numpy().ravel()
    mse = np.mean(d ** 2)
    keep = np.abs(t) > 0.01                  # 0.005, 0.0 and 0.01 (not > tau) are left out
    assert keep.tolist() == [True, False, True, False, False, True]
    rel = np.mean(np.abs(d[keep]) / np.abs(t[keep]))
    got = composite_loss(pred, true, 0.5, 0.5, 0.01)
    assert float(got) == pytest.approx(0.5 * mse + 0.5 * rel, rel=1e-6)
    assert float(composite_loss(pred, true, 1.0, 0.0)) == pytest.approx(mse, rel=1e-6)
    # all-below-tau targets: the relative term is 0, not NaN
    assert float(composite_loss(pred, torch.zeros_like(true), 0.0, 1.0)) == 0.0


def test_teacher_forcing_schedule():
    E = 8
    eps = [teacher_forcing_prob(e, E) for e in range(E)]
    assert eps[0] == 1.0 and eps[-1] == pytest.approx(1 / E)
    assert np.allclose(np.diff(eps), -1 / E)


def test_rollout_teacher_forced_and_free_running():
    torch.manual_seed(0)
    m, _ = get("xhap").module(5)
    B, L, H = 3, 5, 3
    seq_f = torch.randn(B, L + H, 3)
    xo = torch.randn(B, L + H - 1, 6)
    xt, y = seq_f[:, :L], seq_f[:, L:]
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        p1 = rollout(m, xt, xo, y, 1.0, g)
        for h in range(H):                   # eps = 1: every window is the true history
            assert torch.allclose(p1[:, h], m(seq_f[:, h:h + L], xo[:, h:h + L]), atol=1e-6)
        p0 = rollout(m, xt, xo, y, 0.0, g)
        w = xt
        for h in range(H):                   # eps = 0: the model's own estimates are fed back
            ph = m(w, xo[:, h:h + L])
            assert torch.allclose(p0[:, h], ph, atol=1e-6)
            w = torch.cat([w[:, 1:], ph.unsqueeze(1)], 1)


def _toy_split(n=3000):
    t = np.arange(n) / 1000.0
    out = []
    for rep in range(3):
        ph = rep * 0.7
        pos = np.stack([np.sin(2 * np.pi * 1.3 * t + ph), np.cos(2 * np.pi * 0.7 * t), t * 0],
                       1) * 0.02
        vel = np.gradient(pos, axis=0) * 1000
        force = np.stack([np.maximum(0, 40 * pos[:, 0]), 25 * pos[:, 1], 0.1 + 0 * t], 1)
        out.append(Trace(t, pos, vel, force, {"activity": "toy", "repetition": rep}))
    return Split(out[:2], out[2:])


def _cfg(**kw):
    base = {"data.window": 8, "train.windows_per_epoch": 512, "train.batch_size": 64,
            "train.val_windows": 500, "train.horizon": 2, "train.epochs": 2,
            "train.base": "zoh"}
    base.update(kw)
    return Config().replace(**base)


@pytest.mark.slow
def test_resume_equals_straight_run(tmp_path):
    split, cfg = _toy_split(), _cfg()
    train("xhap", split, cfg, tmp_path / "a", progress=False)
    train("xhap", split, cfg, tmp_path / "b", progress=False, stop_after=1)   # "killed"
    train("xhap", split, cfg, tmp_path / "b", progress=False, resume=True)
    ta, ma = W.read(tmp_path / "a" / "last.safetensors")
    tb, mb = W.read(tmp_path / "b" / "last.safetensors")
    assert ma["epoch"] == mb["epoch"] == 1
    assert all(torch.equal(ta[k], tb[k]) for k in ta)
    assert [h["val_mse"] for h in ma["history"]] == [h["val_mse"] for h in mb["history"]]


@pytest.mark.slow
def test_tiny_training_lowers_validation_loss(tmp_path):
    split = _toy_split()
    r = train("tcn", split, _cfg(**{"train.epochs": 4, "train.windows_per_epoch": 2048}),
              tmp_path, progress=False)
    vals = [h["val_mse"] for h in r.history]
    assert vals[-1] < vals[0] * 0.7
    assert (tmp_path / "best.safetensors").exists() and (tmp_path / "best.json").exists()


def test_resume_rejects_other_model(tmp_path):
    from xhap.errors import XhapError

    split, cfg = _toy_split(), _cfg(**{"train.epochs": 1})
    train("xhap", split, cfg, tmp_path, progress=False)
    with pytest.raises(XhapError, match="of model 'xhap'"):
        train("tcn", split, cfg, tmp_path, progress=False, resume=True)


def test_resume_refuses_a_checkpoint_interrupted_between_its_files(tmp_path):
    """Ctrl-C between last.safetensors and last.json, or between the optimiser state and
    last.*: the pieces disagree, and --resume says so instead of training on."""
    from safetensors.torch import save_file

    from xhap.errors import XhapError

    split, cfg = _toy_split(), _cfg(**{"train.epochs": 3})
    train("xhap", split, cfg, tmp_path, progress=False, stop_after=1)
    last = tmp_path / "last.safetensors"
    good = last.read_bytes()
    tensors, man = W.read(last)
    save_file({k: v + 1.0 if v.is_floating_point() else v for k, v in tensors.items()},
              str(last))                               # new tensors, the old manifest
    with pytest.raises(XhapError, match="does not match the manifest"):
        train("xhap", split, cfg, tmp_path, progress=False, resume=True)
    last.write_bytes(good)
    optim = tmp_path / "last.optim.safetensors"
    ot, om = W.read(optim)
    W.save(optim, {k: v * 2 for k, v in ot.items()}, {k: v for k, v in om.items()
                                                      if k not in ("format", "sha256")})
    with pytest.raises(XhapError, match="optimiser state"):
        train("xhap", split, cfg, tmp_path, progress=False, resume=True)


def test_weight_average_is_the_naive_moving_average_and_leaves_training_alone(tmp_path,
                                                                              monkeypatch):
    """``train.ema = a``: the weights trained are those of a run without it (bit for bit),
    and the kept (best) weights are a * avg + (1 - a) * w over every step, the first step
    copied, computed here by a plain loop over the parameters after each Adam step."""
    split = _toy_split()
    after = []
    real = torch.optim.Adam.step

    def step(self, *a, **kw):
        out = real(self, *a, **kw)
        after.append([p.detach().clone() for p in self.param_groups[0]["params"]])
        return out

    monkeypatch.setattr(torch.optim.Adam, "step", step)
    plain = _cfg(**{"train.epochs": 1, "train.horizon": 1})
    train("tcn", split, plain, tmp_path / "plain", progress=False)
    steps, after[:] = list(after), []
    a = 0.9
    train("tcn", split, plain.replace(**{"train.ema": a}), tmp_path / "ema", progress=False)
    assert len(after) == len(steps) > 2
    assert all(torch.equal(x, y) for s, t in zip(steps, after) for x, y in zip(s, t))
    avg = [p.clone() for p in steps[0]]
    for ws in steps[1:]:
        avg = [a * m + (1 - a) * w for m, w in zip(avg, ws)]
    m, _ = get("tcn").module(8, "delta", "zoh")
    names = [n for n, _ in m.named_parameters()]
    last, _ = W.read(tmp_path / "plain" / "last.safetensors")
    ema, man = W.read(tmp_path / "ema" / "last.ema.safetensors")
    assert man["epoch"] == 0
    for n, ref in zip(names, avg):
        assert torch.allclose(ema[f"module.{n}"], ref, rtol=1e-5, atol=1e-7), n
        assert torch.equal(last[n], steps[-1][names.index(n)])
    best, bm = W.read(tmp_path / "ema" / "best.safetensors")
    assert bm["epoch"] == 0                      # the average is what was kept
    assert all(torch.equal(best[n], ema[f"module.{n}"]) for n in names)


@pytest.mark.slow
def test_resume_with_a_weight_average_equals_straight_run(tmp_path):
    split, cfg = _toy_split(), _cfg(**{"train.ema": 0.95})
    train("xhap", split, cfg, tmp_path / "a", progress=False)
    train("xhap", split, cfg, tmp_path / "b", progress=False, stop_after=1)
    train("xhap", split, cfg, tmp_path / "b", progress=False, resume=True)
    for f in ("last.safetensors", "last.ema.safetensors", "best.safetensors"):
        ta, _ = W.read(tmp_path / "a" / f)
        tb, _ = W.read(tmp_path / "b" / f)
        assert all(torch.equal(ta[k], tb[k]) for k in ta), f
    (tmp_path / "b" / "last.ema.safetensors").unlink()
    from xhap.errors import XhapError

    with pytest.raises(XhapError, match="no weight average"):
        train("xhap", split, cfg.replace(**{"train.epochs": 3}), tmp_path / "b",
              progress=False, resume=True)
    with pytest.raises(XhapError, match="train.ema"):       # the recipe must be the same
        train("xhap", split, cfg.replace(**{"train.epochs": 3, "train.ema": 0.0}),
              tmp_path / "b", progress=False, resume=True)


def test_mirror_turns_each_window_by_a_symmetry_of_the_horizontal_plane():
    """Against a naive loop with the 2x2 matrices of the square's 8 symmetries: force window,
    targets, operator position and velocity turned alike per row; z and nothing else kept."""
    from xhap.training.augment import mirror

    rng = np.random.default_rng(0)
    xt = rng.normal(size=(64, 5, 3)).astype(np.float32)
    xo = rng.normal(size=(64, 7, 6)).astype(np.float32)
    y = rng.normal(size=(64, 3, 3)).astype(np.float32)
    a, b, c = mirror(xt, xo, y, np.random.default_rng(9))
    draws = np.random.default_rng(9)
    swap, flip = draws.random(64) < 0.5, draws.random((64, 2)) < 0.5
    seen = set()
    for i in range(64):
        M = np.eye(2)[::-1] if swap[i] else np.eye(2)
        M = np.diag(np.where(flip[i], -1.0, 1.0)) @ M          # swap first, then the signs
        seen.add(tuple(M.ravel()))
        for got, src, cols in ((a, xt, [(0, 2)]), (c, y, [(0, 2)]), (b, xo, [(0, 2), (3, 5)])):
            want = src[i].astype(np.float64).copy()
            for lo, hi in cols:
                want[:, lo:hi] = want[:, lo:hi] @ M.T
            assert np.allclose(got[i], want), i
    assert len(seen) == 8                                       # every symmetry drawn
    assert np.array_equal(a[..., 2], xt[..., 2]) and np.array_equal(b[..., 2], xo[..., 2])
    assert np.array_equal(b[..., 5], xo[..., 5])
    assert not np.shares_memory(a, xt)                          # the batch is not changed
