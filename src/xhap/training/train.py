"""The training loop, top to bottom.

For each epoch e: draw ``windows_per_epoch`` training windows (or all of them), shuffle, and for
each batch roll the model out over H steps; at step h the next input force is the truth with
probability eps_e = 1 - e/E, else the model's own (detached) estimate. The loss is the paper's
composite loss over the H estimates (step h weighted ``horizon_decay^(h-1)``). The model
starts as its base receiver (.start); Adam, StepLR(lr_step, lr_gamma), gradient clipping,
optionally the weights' moving average (``train.ema``: then the average is what selection
scores and training keeps, and ``last.ema.safetensors`` holds it for a resume), selection
each epoch by the rollout score of .selection (the one-step MSE for H = 1; the start is a
candidate, "epoch -1"), early stopping on it, and a checkpoint each epoch:
``last.safetensors`` (+ ``last.json`` manifest, ``last.optim.safetensors`` with the Adam state)
and ``best.safetensors``. ``resume=True`` continues exactly where ``last`` stopped: every random
draw of epoch e comes from ``(seed, model, e)``, so 2 epochs straight equal 1 epoch + resume.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .. import compute
from ..config import Config, rng_for, seed_sequence, to_dict
from ..errors import XhapError
from ..estimators import Normalizer, get
from ..estimators import weights as W
from ..estimators.base import zero_correction
from ..windows import Split, WindowSet, fingerprint
from . import selection as SEL
from . import start as S
from .augment import mirror
from .loss import composite_loss, horizon_weights, teacher_forcing_prob


@dataclass
class TrainResult:
    out_dir: Path
    best_epoch: int
    best_val_mse: float          # the best selection score (.selection; one-step MSE at H = 1)
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0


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
            # drawn on the CPU generator whatever the device: the same draws everywhere
            use_true = (torch.rand(p.shape[0], 1, generator=gen) < eps).to(p.device)
            nxt = torch.where(use_true, y[:, h], p.detach())
            window = torch.cat([window[:, 1:], nxt.unsqueeze(1)], dim=1)
    return torch.stack(preds, dim=1)


def _save_optim(path: Path, opt: torch.optim.Optimizer) -> None:
    sd = opt.state_dict()
    tensors, scalars = {}, {"param_groups": sd["param_groups"], "state": {}}
    for pid, st in sd["state"].items():
        for k, v in st.items():
            if torch.is_tensor(v) and v.dim() > 0:
                tensors[f"{pid}.{k}"] = v
            else:
                scalars["state"].setdefault(str(pid), {})[k] = float(v)
    W.save(path, tensors, {"optimizer": scalars}, max_abs=float("inf"))   # Adam's moments


def _load_optim(path: Path, opt: torch.optim.Optimizer) -> None:
    tensors, manifest = W.read(path, max_abs=float("inf"))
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
           deadline: float | None = None, t_start: float = 0.0,
           avg=None, aug_rng: np.random.Generator | None = None) -> tuple[float, int]:
    """One pass over the windows ``order`` in batches: rollout, composite loss, Adam step
    (and the weights' moving average ``avg``, when training keeps one).
    Returns (summed batch loss, batches); ``desc`` shows a progress bar; past ``deadline``
    (``time.perf_counter()``) the epoch ends early, and before it the teacher-forcing
    probability falls with the budget spent, batch by batch (``min(eps, 1 - spent)``), so a
    budget of one or two epochs still ends on the model's own estimates."""
    module.train()
    batches = range(0, order.size, tc.batch_size)
    bar = None
    if desc:
        from tqdm import tqdm

        bar = tqdm(batches, desc=desc, leave=False, unit="batch")
        batches = bar
    run_loss, nb = 0.0, 0
    H = ws.H
    dev = next(module.parameters()).device
    weights = None if tc.horizon_decay == 1.0 or H == 1 else horizon_weights(H, tc.horizon_decay)
    for i in batches:
        if deadline is not None and nb and time.perf_counter() > deadline:
            break
        batch = ws.gather(order[i:i + tc.batch_size])
        if aug_rng is not None:                 # train.augment (xhap.training.augment)
            batch = mirror(*batch, aug_rng)
        xt, xo, y = (torch.from_numpy(a).to(dev) for a in batch)
        e = eps
        if deadline is not None:
            e = max(0.0, min(eps, 1.0 - (time.perf_counter() - t_start) / (deadline - t_start)))
        preds = rollout(module, xt, xo, y, e, gen)
        loss = composite_loss(preds, y, tc.lambda_mse, tc.lambda_rel, tc.tau, weights)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tc.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(module.parameters(), tc.grad_clip)
        opt.step()
        if avg is not None:
            avg.update_parameters(module)
        run_loss += float(loss.detach())
        nb += 1
        if bar is not None and nb % 20 == 0:
            bar.set_postfix(loss=f"{run_loss / nb:.4f}")
    return run_loss, nb


def _selection(split: Split, cfg: Config, L: int, H: int):
    """(windows, their fixed seeded subset, step weights, select) for the selection split:
    free-running rollouts of H steps scored with the loss's step weights (.selection); with
    H > 1, ``val_windows / H`` windows, so selection costs what it did at H = 1.
    ``select(module)`` -> (selection score, one-step MSE)."""
    tc = cfg.train
    val_ws = WindowSet(split.val, L, H)
    vrng = rng_for(cfg.seed, "val-windows")
    n_val = len(val_ws) if tc.val_windows == 0 else min(max(1, tc.val_windows // H),
                                                        len(val_ws))
    val_idx = np.sort(vrng.choice(len(val_ws), n_val, replace=False))
    weights = horizon_weights(H, tc.horizon_decay).numpy()

    def select(m) -> tuple[float, float]:
        e = SEL.rollout_errors(SEL.module_predict(m), val_ws, val_idx)
        return SEL.score(e, weights), float(e[0])

    return val_ws, val_idx, weights, select


def _averaged(module, decay: float):
    """The moving average of ``module``'s weights (``train.ema``; None for 0): a copy whose
    parameters follow ``decay * avg + (1 - decay) * w`` after every step (the first step
    copies), buffers (normaliser, base) as the module's."""
    if not decay:
        return None
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    return AveragedModel(module, multi_avg_fn=get_ema_multi_avg_fn(decay), use_buffers=False)


def _writer(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise XhapError("TensorBoard logging needs the 'tensorboard' package") from None
    return SummaryWriter(str(out / "tb"))


def _checkpoint(last: Path, name: str, L: int, tc=None):
    """(tensors, manifest) of the checkpoint to resume, checked against this run (model,
    window, and the recipe keys that change what is trained or how it is scored)."""
    if not last.exists():
        raise XhapError(f"{last.parent}: nothing to resume (no last.safetensors)")
    tensors, man = W.read(last)
    if man.get("model") != name:
        raise XhapError(f"{last}: checkpoint is of model {man.get('model')!r}, not {name!r}")
    if man.get("window") != L:
        raise XhapError(f"{last}: checkpoint window {man.get('window')} != data.window {L}")
    was = man.get("train", {})
    for k in ("output", "base", "horizon", "horizon_decay", "ema", "augment"):
        if tc is not None and k in was and was[k] != getattr(tc, k):
            raise XhapError(f"{last}: checkpoint trained with train.{k} = {was[k]!r}, this run "
                            f"has {getattr(tc, k)!r} (resume with the same recipe)")
    return tensors, man


def _first_best(module, chosen: S.Start, select, path: Path, manifest_base: dict) -> float:
    """Epoch -1: the starting point is a selection candidate like every epoch, so the kept
    model is never worse on the selection split than where it started (the base receiver, from
    a zero correction). Returns the best score."""
    best, one = select(module)
    W.save(path, module.state_dict(),
           {**manifest_base, "epoch": -1, "metrics": {"val_mse": one, "val_score": best}})
    chosen.record["start_val_score"] = best
    return best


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
    dev = compute.device()
    t_start = time.perf_counter()

    norm = Normalizer.fit(split.train)
    train_ws = WindowSet(split.train, L, H)
    val_ws, val_idx, weights, select = _selection(split, cfg, L, H)

    last = out / "last.safetensors"
    deadline = t_start + 60.0 * tc.budget_min if tc.budget_min > 0 else None
    man = None
    if resume:
        tensors, man = _checkpoint(last, name, L, tc)
        begin = man.get("start") or {"base": "zoh" if man.get("output") == "delta" else "none"}
        chosen = S.Start(begin["base"], None, record=begin)
    else:
        chosen = _start(split, cfg, val_ws, val_idx, weights)

    module, arch = _build(name, cfg, chosen, norm)
    module.to(dev)
    opt = torch.optim.Adam(module.parameters(), lr=tc.lr)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=tc.lr_step, gamma=tc.lr_gamma)
    prov = provenance or {"dataset": fingerprint(split.train + split.val)}
    manifest_base = {"model": name, "window": L, "output": tc.output, "base": chosen.base,
                     "recipe": tc.recipe, "config": to_dict(arch),
                     "train": to_dict(tc), "seed": cfg.seed, **prov,
                     "epochs_planned": E, "start": chosen.record}

    start, history, best, best_epoch, bad = 0, [], float("inf"), -1, 0
    if resume:
        start, history, best, best_epoch, bad = _resume(module, opt, sched, tensors, man, last)
    else:
        best = _first_best(module, chosen, select, out / "best.safetensors", manifest_base)
        if progress:
            print(f"{name}: starts from random weights on base {chosen.base}: selection "
                  f"score {best:.3e} N^2", flush=True)
    avg = _averaged(module, tc.ema)            # after the start is settled
    if resume and avg is not None:
        _resume_average(avg, last.parent / "last.ema.safetensors", man)
    kept = module if avg is None else avg.module       # what is scored and kept
    writer = _writer(out) if tensorboard else None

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
        aug = rng_for(cfg.seed, "augment", name, epoch) if tc.augment == "mirror" else None
        run_loss, nb = _epoch(module, opt, train_ws, order, tc, eps, gen,
                              f"{name} epoch {epoch + 1}/{E}" if progress else None, deadline,
                              t_start, avg, aug)
        lr = opt.param_groups[0]["lr"]           # the rate this epoch trained at
        sched.step()
        val, one = select(kept)
        rec = {"epoch": epoch, "train_loss": run_loss / max(nb, 1), "val_mse": one,
               "val_score": val, "teacher_forcing": eps, "lr": lr,   # eps: the epoch's cap
               "seconds": time.perf_counter() - t_start}
        history.append(rec)
        if progress:
            print(f"{name} epoch {epoch + 1}/{E}: loss {rec['train_loss']:.4f} "
                  f"val_mse {one:.3e} score {val:.3e} N^2 (tf {eps:.2f}, "
                  f"{rec['seconds']:.0f} s)", flush=True)
        if writer is not None:
            for k in ("train_loss", "val_mse", "val_score", "lr", "teacher_forcing"):
                writer.add_scalar(k, rec[k], epoch)
        if val < best:
            best, best_epoch, bad = val, epoch, 0
            W.save(out / "best.safetensors", kept.state_dict(),
                   {**manifest_base, "epoch": epoch, "metrics": {"val_mse": one,
                                                                 "val_score": val}})
        else:
            bad += 1
        _save_optim(out / "last.optim.safetensors", opt)
        ema_sha = _save_average(avg, out / "last.ema.safetensors", epoch)
        optim_sha = W.saved_sha256(out / "last.optim.safetensors")
        W.save(last, module.state_dict(),
               {**manifest_base, "epoch": epoch, "history": history, "best_score": best,
                "best_val_mse": best,
                "best_epoch": best_epoch, "bad_epochs": bad, "scheduler": sched.state_dict(),
                "torch_rng": torch.get_rng_state().tolist(), "optim_sha256": optim_sha,
                "ema_sha256": ema_sha,
                # the scores of the kept weights (with train.ema, the average's)
                "metrics": {"val_mse": one, "val_score": val}})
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


def _save_average(avg, path: Path, epoch: int) -> str | None:
    """Save the weights' average (n_averaged with it) for a resume; its sha256 (None: none)."""
    if avg is None:
        return None
    W.save(path, avg.state_dict(), {"epoch": epoch})
    return W.saved_sha256(path)


def _resume_average(avg, path: Path, man: dict) -> None:
    """The weights' average saved with the checkpoint ``man`` (its epoch and sha256), into
    ``avg``."""
    t, m = W.read(path) if path.exists() else (None, {})
    if m.get("epoch") != man["epoch"] or man.get("ema_sha256") not in (None, m.get("sha256")):
        raise XhapError(f"{path}: no weight average of epoch {man['epoch']} (train.ema) that "
                        f"matches last.safetensors; nothing to resume safely")
    avg.load_state_dict(t)


def _resume(module, opt, sched, tensors, man: dict, last: Path) -> tuple:
    """Load the checkpoint ``last`` into the module, optimiser, scheduler and torch's RNG;
    returns (first epoch, history, best score, best epoch, bad epochs). The optimiser state
    must be the one ``last`` was saved with (its sha256 in the manifest)."""
    W.load_state(module, tensors, last)
    optim = last.parent / "last.optim.safetensors"
    if man.get("optim_sha256") not in (None, W.read(optim)[1].get("sha256")):
        raise XhapError(f"{optim}: the optimiser state is not the one {last.name} was saved "
                        f"with (an interrupted checkpoint?); nothing to resume safely")
    _load_optim(optim, opt)
    sched.load_state_dict(man["scheduler"])
    torch.set_rng_state(torch.tensor(man["torch_rng"], dtype=torch.uint8))
    return (man["epoch"] + 1, man["history"], man.get("best_score", man["best_val_mse"]),
            man["best_epoch"], man["bad_epochs"])


def _build(name: str, cfg: Config, chosen: S.Start, norm: Normalizer):
    """The module to train: this dataset's normaliser and base, random weights and, on a
    base, a zero correction (a fresh model starts as its base receiver)."""
    torch.manual_seed(_torch_seed(cfg.seed, "init", name))
    module, arch = get(name).module(cfg.data.window, cfg.train.output, chosen.base)
    module.set_normalizer(norm)
    if chosen.ridge is not None:
        module.anchor.set_ridge(chosen.ridge)
    if chosen.base != "none":
        zero_correction(module)
    return module, arch


def _start(split: Split, cfg: Config, val_ws: WindowSet, val_idx: np.ndarray,
           weights) -> S.Start:
    """The base receiver of a fresh run (:mod:`.start`)."""
    base, ridge, record = S.choose_base(split, cfg, val_ws, val_idx, weights)
    return S.Start(base, ridge, record)
