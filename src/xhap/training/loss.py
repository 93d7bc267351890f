"""Composite loss (paper Eqs. 27-29) and the teacher-forcing schedule (Eq. 30)."""

from __future__ import annotations

import torch


def composite_loss(pred: torch.Tensor, target: torch.Tensor, lambda_mse: float = 0.5,
                   lambda_rel: float = 0.5, tau: float = 0.01) -> torch.Tensor:
    """L = l_mse * mean((Y^ - Y)^2) + l_rel * mean_{|Y| > tau} |Y^ - Y| / |Y|.

    ``pred``/``target`` are [B, H, 3] (or [B, 3]) in newtons; the relative term runs over the
    components whose true magnitude exceeds ``tau`` (0 if there are none).
    """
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
