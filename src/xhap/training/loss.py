"""Composite loss (paper Eqs. 27-29) and the teacher-forcing schedule (Eq. 30)."""

from __future__ import annotations

import torch


def composite_loss(pred: torch.Tensor, target: torch.Tensor, lambda_mse: float = 0.5,
                   lambda_rel: float = 0.5, tau: float = 0.01,
                   step_weights: torch.Tensor | None = None) -> torch.Tensor:
    """L = l_mse * mean((Y^ - Y)^2) + l_rel * mean_{|Y| > tau} |Y^ - Y| / |Y|.

    ``pred``/``target`` are [B, H, 3] (or [B, 3]) in newtons; the relative term runs over the
    components whose true magnitude exceeds ``tau`` (0 if there are none). ``step_weights``
    [H] (summing to 1) weight the squared error of each rollout step; None: equal (the mean).
    """
    if step_weights is not None and pred.dim() == 3:
        mse = (((pred - target) ** 2).mean(dim=(0, 2)) * step_weights).sum()
    else:
        mse = torch.mean((pred - target) ** 2)
    mask = target.abs() > tau
    if mask.any():
        rel = ((pred - target).abs()[mask] / target.abs()[mask]).mean()
    else:
        rel = pred.new_zeros(())
    return lambda_mse * mse + lambda_rel * rel


def teacher_forcing_prob(epoch: int, epochs: int) -> float:
    """eps_e = 1 - e / E for epoch e = 0 .. E-1 (all teacher forcing in the first epoch)."""
    return 1.0 - epoch / epochs


def horizon_weights(H: int, decay: float) -> torch.Tensor:
    """w_h = decay^(h-1) / sum, h = 1..H: the chance that a burst reaches its h-th sample when
    each lost sample is followed by another with probability ``decay`` (geometric bursts)."""
    w = torch.tensor([decay ** h for h in range(H)], dtype=torch.float64)
    return (w / w.sum()).float()
