"""xHAP: two GRU encoders fused by cross-attention (paper Algorithm 1, Eqs. 15-26).

    S_top = GRU_top(X_top)            [B, L, D]      r_top = S_top[:, -1]   (Eq. 18)
    S_op  = GRU_op(X_op)              [B, L, D]
    q_i = W_Q^(i) r_top,  K_i = S_op W_K^(i),  V_i = S_op W_V^(i)       (Eqs. 19-21)
    alpha_i = softmax(K_i q_i / sqrt(d_h)),  a_i = V_i^T alpha_i          (Eqs. 22-23)
    a = W_O [a_1; ...; a_h]                                              (Eq. 24)
    z = [r_top; a]  [B, 2D]  ->  Y = W_2 ReLU(W_1 z + b_1) + b_2         (Eqs. 25-26)

D = 128, h = 8, d_h = 16, head 256 -> 32 -> 3: 177,667 parameters (the projections carry
biases, as ``nn.MultiheadAttention``'s do).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from .spec import LearnedSpec


@dataclass(frozen=True)
class XHapConfig:
    d_top: int = 3
    d_op: int = 6
    d_model: int = 128
    n_heads: int = 8
    d_hidden: int = 32


class XHap(nn.Module):
    def __init__(self, cfg: XHapConfig = XHapConfig()):
        super().__init__()
        if cfg.d_model % cfg.n_heads:
            raise ValueError("d_model must be divisible by n_heads")
        self.cfg = cfg
        D = cfg.d_model
        self.gru_top = nn.GRU(cfg.d_top, D, batch_first=True)
        self.gru_op = nn.GRU(cfg.d_op, D, batch_first=True)
        self.w_q = nn.Linear(D, D)
        self.w_k = nn.Linear(D, D)
        self.w_v = nn.Linear(D, D)
        self.w_o = nn.Linear(D, D)
        self.head = nn.Sequential(nn.Linear(2 * D, cfg.d_hidden), nn.ReLU(),
                                  nn.Linear(cfg.d_hidden, cfg.d_top))

    def attend(self, r_top: torch.Tensor, s_op: torch.Tensor):
        """Cross-attention of the single query r_top [B, D] over s_op [B, L, D].

        Returns (a [B, D], alpha [B, h, L])."""
        B, L, D = s_op.shape
        h = self.cfg.n_heads
        dh = D // h
        q = self.w_q(r_top).view(B, h, 1, dh)
        k = self.w_k(s_op).view(B, L, h, dh).transpose(1, 2)          # [B, h, L, dh]
        v = self.w_v(s_op).view(B, L, h, dh).transpose(1, 2)
        scores = (k @ q.transpose(-1, -2)).squeeze(-1) / math.sqrt(dh)  # [B, h, L]
        alpha = torch.softmax(scores, dim=-1)
        heads = (alpha.unsqueeze(-2) @ v).squeeze(-2)                  # [B, h, dh]
        return self.w_o(heads.reshape(B, D)), alpha

    def forward(self, force: torch.Tensor, operator: torch.Tensor) -> torch.Tensor:
        """force [B, L, 3], operator [B, L, 6] (normalised) -> [B, 3]."""
        s_top, _ = self.gru_top(force)
        s_op, _ = self.gru_op(operator)
        r_top = s_top[:, -1]
        a, _ = self.attend(r_top, s_op)
        return self.head(torch.cat([r_top, a], dim=-1))

    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


SPEC = LearnedSpec("xhap", "two GRU encoders + 8-head cross-attention (the paper's)",
                   ("native", "torch", "onnx"), core=XHap, config_for=lambda window: XHapConfig())
