"""The training loop, top to bottom.

For each epoch e: draw ``windows_per_epoch`` training windows (or all of them), shuffle, and for
each batch roll the model out over H steps; at step h the next input force is the truth with
probability eps_e = 1 - e/E, else the model's own (detached) estimate. The loss is the paper's
composite loss over the H estimates. Adam, StepLR(lr_step, lr_gamma), gradient clipping,
validation (one-step MSE in N^2) each epoch, early stopping on it, and a checkpoint each epoch:
``last.safetensors`` (+ ``last.json`` manifest, ``last.optim.safetensors`` with the Adam state)
and ``best.safetensors``. ``resume=True`` continues exactly where ``last`` stopped: every random
draw of epoch e comes from ``(seed, model, e)``, so 2 epochs straight equal 1 epoch + resume.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..config import Config, rng_for, seed_sequence, to_dict
from ..errors import XhapError
from ..estimators import Normalizer, get
from ..estimators import weights as W
from ..windows import Split, WindowSet
from .loss import composite_loss, teacher_forcing_prob


@dataclass
class TrainResult:
    out_dir: Path
    best_epoch: int
    best_val_mse: float
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0


def fingerprint(traces) -> str:
    h = hashlib.sha256()
    for t in traces:
        h.update(str(t.meta.get("activity")).encode())
        h.update(np.ascontiguousarray(t.force[::97], np.float32).tobytes())
    return h.hexdigest()[:16]


def _torch_seed(seed: int, *stream) -> int:
    return int(seed_sequence(seed, *stream).generate_state(1, np.uint64)[0] >> 1)


def rollout(module, xt, xo, y, eps: float, gen: torch.Generator):
    """Scheduled-sampling rollout.

    xt [B, L, 3], xo [B, L+H-1, 6], y [B, H, 3] -> preds [B, H, 3].
    """
    L, H = xt.shape[1], y.shape[1]
    window = xt
    preds = []
    for h in range(H):
        p = module(window, xo[:, h:h + L])
        preds.append(p)
        if h + 1 < H:
            use_true = torch.rand(p.shape[0], 1, generator=gen) < eps
            nxt = torch.where(use_true, y[:, h], p.detach())
            window = torch.cat([window[:, 1:], nxt.unsqueeze(1)], dim=1)
    return torch.stack(preds, dim=1)


@torch.inference_mode()
def evaluate_mse(module, ws: WindowSet, idx: np.ndarray, batch: int = 4096) -> float:
    module.eval()
    se, n = 0.0, 0
    for i in range(0, idx.size, batch):
        xt, xo, y = ws.gather(idx[i:i + batch])
        p = module(torch.from_numpy(xt), torch.from_numpy(xo[:, :ws.L]))
        se += float(((p - torch.from_numpy(y[:, 0])) ** 2).sum())
        n += p.numel()
    return se / max(n, 1)


def _save_optim(path: Path, opt: torch.optim.Optimizer) -> None:
    sd = opt.state_dict()
    tensors, scalars = {}, {"param_groups": sd["param_groups"], "state": {}}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            if torch.is_tensor(v) and v.dim() > 0:
                tensors[f"{pid}.{k}"] = v
            else:
                scalars["state"].setdefault(str(pid), {})[k] = float(v)
    W.save(path, tensors, {"optimizer": scalars})


def _load_optim(path: Path, opt: torch.optim.Optimizer) -> None:
    tensors, manifest = W.read(path)
    sc = manifest["optimizer"]
    state = {}
    for pid, st in sc["state"].items():
        s = {k: torch.tensor(v) for k, v in st.items()}
        for name, t in tensors.items():
            p, k = name.split(".", 1)
            if p == pid:
                s[k] = t
        state[int(pid)] = s
    opt.load_state_dict({"state": state, "param_groups": sc["param_groups"]})


def _epoch(module, opt, ws: WindowSet, order: np.ndarray, tc, eps: float,
           gen: torch.Generator, desc: str | None,
           deadline: float | None = None) -> tuple[float, int]:
    """One pass over the windows ``order`` in batches: rollout, composite loss, Adam step.
    Returns (summed batch loss, batches); ``desc`` shows a progress bar; past ``deadline``
    (``time.perf_counter()``) the epoch ends early."""
    module.train()
    batches = range(0, order.size, tc.batch_size)
    bar = None
    if desc:
        from tqdm import tqdm

        bar = tqdm(batches, desc=desc, leave=False, unit="batch")
        batches = bar
    run_loss, nb = 0.0, 0
    for i in batches:
        if deadline is not None and nb and time.perf_counter() > deadline:
            break
        xt, xo, y = (torch.from_numpy(a) for a in ws.gather(order[i:i + tc.batch_size]))
        preds = rollout(module, xt, xo, y, eps, gen)
        loss = composite_loss(preds, y, tc.lambda_mse, tc.lambda_rel, tc.tau)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tc.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(module.parameters(), tc.grad_clip)
        opt.step()
        run_loss += float(loss.detach())
        nb += 1
        if bar is not None and nb % 20 == 0:
            bar.set_postfix(loss=f"{run_loss / nb:.4f}")
    return run_loss, nb


def train(name: str, split: Split, cfg: Config, out_dir: str | Path, epochs: int | None = None,
          resume: bool = False, progress: bool = True, tensorboard: bool = False,
          stop_after: int | None = None, provenance: dict | None = None) -> TrainResult:
    """Train learned model ``name`` on ``split``; checkpoints in ``out_dir``.

    ``stop_after`` ends the run after that many epochs of *this call* (to test resume).
    ``train.budget_min`` > 0 caps the wall time of this call (whichever of the epochs and the
    budget ends first; the last, partial epoch is validated and kept); the teacher-forcing
    probability then decays over whichever is shorter, so a budgeted run still ends on its
    own estimates. ``provenance`` (dataset
    fingerprint, name, splits) goes into every manifest; default: the split's fingerprint.
    """
    tc = cfg.train
    E = epochs or tc.epochs
    L, H = cfg.data.window, tc.horizon
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if tc.threads:
        torch.set_num_threads(tc.threads)
    t_start = time.perf_counter()

    norm = Normalizer.fit(split.train)
    train_ws = WindowSet(split.train, L, H)
    val_ws = WindowSet(split.val, L, 1)
    vrng = rng_for(cfg.seed, "val-windows")
    n_val = len(val_ws) if tc.val_windows == 0 else min(tc.val_windows, len(val_ws))
    val_idx = np.sort(vrng.choice(len(val_ws), n_val, replace=False))

    torch.manual_seed(_torch_seed(cfg.seed, "init", name))
    module, arch = get(name).module(L, tc.output)
    module.set_normalizer(norm)
    opt = torch.optim.Adam(module.parameters(), lr=tc.lr)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=tc.lr_step, gamma=tc.lr_gamma)
    prov = provenance or {"dataset": fingerprint(split.train + split.val)}
    deadline = t_start + 60.0 * tc.budget_min if tc.budget_min > 0 else None
    manifest_base = {"model": name, "window": L, "output": tc.output, "recipe": tc.recipe,
                     "config": to_dict(arch),
                     "train": to_dict(tc), "seed": cfg.seed, **prov,
                     "epochs_planned": E}

    start, history, best, best_epoch, bad = 0, [], float("inf"), -1, 0
    last = out / "last.safetensors"
    if resume:
        if not last.exists():
            raise XhapError(f"{out}: nothing to resume (no last.safetensors)")
        tensors, man = W.read(last)
        if man.get("model") != name:
            raise XhapError(f"{last}: checkpoint is of model {man.get('model')!r}, not {name!r}")
        if man.get("window") != L:
            raise XhapError(f"{last}: checkpoint window {man.get('window')} != data.window {L}")
        W.load_state(module, tensors, last)
        _load_optim(out / "last.optim.safetensors", opt)
        sched.load_state_dict(man["scheduler"])
        start, history = man["epoch"] + 1, man["history"]
        best, best_epoch, bad = man["best_val_mse"], man["best_epoch"], man["bad_epochs"]
        torch.set_rng_state(torch.tensor(man["torch_rng"], dtype=torch.uint8))
    writer = None
    if tensorboard:
        try:
            from torch.utils.tensorboard import SummaryWriter

            writer = SummaryWriter(str(out / "tb"))
        except ImportError:
            raise XhapError("TensorBoard logging needs the 'tensorboard' package") from None

    done_this_call = 0
    for epoch in range(start, E):
        if bad >= tc.patience:
            break
        eps = teacher_forcing_prob(epoch, E)
        if deadline is not None:        # a budget that ends first: decay over the budget
            spent = (time.perf_counter() - t_start) / (deadline - t_start)
            eps = max(0.0, min(eps, 1.0 - spent))
        rng = rng_for(cfg.seed, "train", name, epoch)
        gen = torch.Generator().manual_seed(_torch_seed(cfg.seed, "tf", name, epoch))
        torch.manual_seed(_torch_seed(cfg.seed, "dropout", name, epoch))
        n = len(train_ws) if tc.windows_per_epoch == 0 else min(tc.windows_per_epoch,
                                                                 len(train_ws))
        order = rng.choice(len(train_ws), n, replace=False)
        run_loss, nb = _epoch(module, opt, train_ws, order, tc, eps, gen,
                              f"{name} epoch {epoch + 1}/{E}" if progress else None, deadline)
        lr = opt.param_groups[0]["lr"]           # the rate this epoch trained at
        sched.step()
        val = evaluate_mse(module, val_ws, val_idx)
        rec = {"epoch": epoch, "train_loss": run_loss / max(nb, 1), "val_mse": val,
               "teacher_forcing": eps, "lr": lr,
               "seconds": time.perf_counter() - t_start}
        history.append(rec)
        if progress:
            print(f"{name} epoch {epoch + 1}/{E}: loss {rec['train_loss']:.4f} "
                  f"val_mse {val:.3e} N^2 (tf {eps:.2f}, {rec['seconds']:.0f} s)", flush=True)
        if writer is not None:
            for k in ("train_loss", "val_mse", "lr", "teacher_forcing"):
                writer.add_scalar(k, rec[k], epoch)
        if val < best:
            best, best_epoch, bad = val, epoch, 0
            W.save(out / "best.safetensors", module.state_dict(),
                   {**manifest_base, "epoch": epoch, "metrics": {"val_mse": val}})
        else:
            bad += 1
        _save_optim(out / "last.optim.safetensors", opt)
        W.save(last, module.state_dict(),
               {**manifest_base, "epoch": epoch, "history": history, "best_val_mse": best,
                "best_epoch": best_epoch, "bad_epochs": bad, "scheduler": sched.state_dict(),
                "torch_rng": torch.get_rng_state().tolist(), "metrics": {"val_mse": val}})
        done_this_call += 1
        if deadline is not None and time.perf_counter() > deadline:
            if progress:
                print(f"{name}: time budget of {tc.budget_min:g} min reached", flush=True)
            break
        if stop_after is not None and done_this_call >= stop_after:
            break
    if writer is not None:
        writer.close()
    return TrainResult(out, best_epoch, best, history, time.perf_counter() - t_start)


def fit(name: str, split: Split, cfg: Config, max_windows: int = 200_000):
    """Fit a closed-form ("fitted") estimator on (a seeded subsample of) the training windows
    of length ``data.window``."""
    spec = get(name)
    if spec.kind != "fitted":
        raise XhapError(f"model {name!r} is {spec.kind}, not fitted in closed form")
    ws = WindowSet(split.train, cfg.data.window, 1)
    rng = rng_for(cfg.seed, name)
    idx = np.sort(rng.choice(len(ws), min(max_windows, len(ws)), replace=False))
    xt, xo, y = ws.gather(idx)
    return spec.build(cfg.data.window, cfg.train).fit(xt, xo[:, :ws.L], y[:, 0])


def fit_ridge(split: Split, cfg: Config, max_windows: int = 200_000):
    return fit("ridge", split, cfg, max_windows)
