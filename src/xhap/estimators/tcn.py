"""TCN after Borovykh et al. 2018 (conditional time series forecasting with dilated convolutions).

Input: the force series and the operator series aligned step by step ([B, L, 3] and [B, L, 6];
step i pairs force[t-L+i] with operator[t-L+1+i]). A 1x1 convolution lifts each series to C
channels; each of n layers adds a residual ``ReLU(W_l * h + V_l * c)`` where ``*`` is a causal
convolution with kernel 2 and dilation 2^l, and the operator features c condition every layer
through their own parallel convolution. A 1x1 convolution reads the force at the last step.
The receptive field 2^n covers L (n = ceil(log2 L), at least 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from .spec import LearnedSpec


@dataclass(frozen=True)
class TCNConfig:
    d_top: int = 3
    d_op: int = 6
    channels: int = 103
    layers: int = 5


class CausalConv(nn.Module):
    def __init__(self, c_in: int, c_out: int, dilation: int):
        super().__init__()
        self.pad = dilation
        self.conv = nn.Conv1d(c_in, c_out, kernel_size=2, dilation=dilation)

    def forward(self, x):                     # [B, C, L] -> [B, C, L]
        return self.conv(F.pad(x, (self.pad, 0)))


class TCN(nn.Module):
    def __init__(self, cfg: TCNConfig = TCNConfig()):
        super().__init__()
        self.cfg = cfg
        C = cfg.channels
        self.lift_x = nn.Conv1d(cfg.d_top, C, 1)
        self.lift_c = nn.Conv1d(cfg.d_op, C, 1)
        self.conv_x = nn.ModuleList(CausalConv(C, C, 2 ** i) for i in range(cfg.layers))
        self.conv_c = nn.ModuleList(CausalConv(C, C, 2 ** i) for i in range(cfg.layers))
        self.out = nn.Conv1d(C, cfg.d_top, 1)

    @property
    def receptive_field(self) -> int:
        return 2 ** self.cfg.layers

    def forward(self, force: torch.Tensor, operator: torch.Tensor) -> torch.Tensor:
        h = self.lift_x(force.transpose(1, 2))
        c = self.lift_c(operator.transpose(1, 2))
        for cx, cc in zip(self.conv_x, self.conv_c):
            h = h + F.relu(cx(h) + cc(c))
        return self.out(h[:, :, -1:]).squeeze(-1)

    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


def layers_for(window: int) -> int:
    return max(5, math.ceil(math.log2(max(window, 2))))


SPEC = LearnedSpec("tcn", "learned", "dilated causal TCN with operator conditioning "
                   "(Borovykh 2018)", ("torch", "onnx"), core=TCN,
                   config_for=lambda window: TCNConfig(layers=layers_for(window)))
