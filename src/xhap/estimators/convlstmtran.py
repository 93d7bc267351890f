"""ConvLSTMTran after Kokkinis et al. 2025 (arXiv 2507.00571): convolutions -> LSTM ->
Transformer encoder -> linear head.

The two series are concatenated per step ([B, L, 9]); two 1-D convolutions (kernel 3, same
padding, ReLU) extract local features, an LSTM encodes them in time, a Transformer encoder
(learned positional embedding, 3 layers, 4 heads) relates all steps, and a linear layer maps
the last step to the force. About 716K parameters.

Only the last step's output is read, so the last encoder layer is evaluated at the last step
alone (its query; keys and values over every step): a third less arithmetic, the same function
(:meth:`ConvLSTMTran.forward_full`, every step through every layer, is the reference the tests
compare it with, equal to float rounding).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from .spec import LearnedSpec


@dataclass(frozen=True)
class ConvLSTMTranConfig:
    d_in: int = 9
    conv_channels: int = 64
    d_model: int = 128
    n_heads: int = 4
    n_layers: int = 3
    d_ff: int = 512
    max_len: int = 64
    dropout: float = 0.0


class ConvLSTMTran(nn.Module):
    def __init__(self, cfg: ConvLSTMTranConfig = ConvLSTMTranConfig()):
        super().__init__()
        self.cfg = cfg
        C = cfg.conv_channels
        self.conv = nn.Sequential(nn.Conv1d(cfg.d_in, C, 3, padding=1), nn.ReLU(),
                                  nn.Conv1d(C, C, 3, padding=1), nn.ReLU())
        self.lstm = nn.LSTM(C, cfg.d_model, batch_first=True)
        self.pos = nn.Parameter(torch.zeros(1, cfg.max_len, cfg.d_model))
        layer = nn.TransformerEncoderLayer(cfg.d_model, cfg.n_heads, cfg.d_ff, cfg.dropout,
                                           batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)
        self.head = nn.Linear(cfg.d_model, 3)

    def forward(self, force: torch.Tensor, operator: torch.Tensor) -> torch.Tensor:
        x = torch.cat([force, operator], dim=-1)
        L = x.shape[1]
        if L > self.cfg.max_len:
            raise ValueError(f"window {L} longer than max_len {self.cfg.max_len}")
        h = self.conv(x.transpose(1, 2)).transpose(1, 2)
        h, _ = self.lstm(h)
        h = h + self.pos[:, :L]
        *first, last = self.encoder.layers
        for layer in first:
            h = layer(h)
        return self.head(_last_step(last, h))

    def forward_full(self, force: torch.Tensor, operator: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` with every step through every encoder layer (reference)."""
        x = torch.cat([force, operator], dim=-1)
        h = self.conv(x.transpose(1, 2)).transpose(1, 2)
        h, _ = self.lstm(h)
        h = self.encoder(h + self.pos[:, :x.shape[1]])
        return self.head(h[:, -1])

    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


def _last_step(layer: nn.TransformerEncoderLayer, h: torch.Tensor) -> torch.Tensor:
    """A post-norm encoder layer's output at the last step only: [B, L, D] -> [B, D]."""
    if layer.norm_first:
        raise ValueError("only post-norm encoder layers are supported")
    q = h[:, -1:]
    a = layer.self_attn(q, h, h, need_weights=False)[0]
    x = layer.norm1(q + layer.dropout1(a))
    x = layer.norm2(x + layer._ff_block(x))
    return x[:, 0]


SPEC = LearnedSpec("convlstmtran", "conv -> LSTM -> Transformer (Kokkinis 2025)",
                   ("torch", "onnx"), core=ConvLSTMTran,
                   config_for=lambda window: ConvLSTMTranConfig(max_len=max(64, window)))
