"""TCN after Borovykh et al. 2018 (conditional time series forecasting with dilated convolutions).

Input: the force series and the operator series aligned step by step ([B, L, 3] and [B, L, 6];
step i pairs force[t-L+i] with operator[t-L+1+i]). A 1x1 convolution lifts each series to C
channels; each of n layers adds a residual ``ReLU(W_l * h + V_l * c)`` where ``*`` is a causal
convolution with kernel 2 and dilation 2^l, and the operator features c condition every layer
through their own parallel convolution. A 1x1 convolution reads the force at the last step.
The receptive field 2^n covers L (n = ceil(log2 L), at least 5).

Only the last step's output is read, so :meth:`TCN.forward` evaluates each layer only at the
steps that output depends on (layer l at p needs layer l-1 at p and p - 2^l): for L = 20 and 5
layers 21 step-evaluations instead of 100, each layer one matrix product over the stacked taps
``[h(p - d), h(p), c(p - d), c(p)]``. The parameters stay those of the convolutions;
:meth:`TCN.forward_conv` is the plain convolutional form over every step, the reference the
tests compare it with (equal to float rounding).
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
        plan = self._plan(int(force.shape[1]))   # int: a constant when traced for ONNX
        C = self.cfg.channels
        h = force @ self.lift_x.weight[:, :, 0].T + self.lift_x.bias       # [B, L, C]
        c = operator @ self.lift_c.weight[:, :, 0].T + self.lift_c.bias
        zero = h.new_zeros(h.shape[0], 1, C)
        c = torch.cat([zero, c], dim=1)              # index 0: the causal padding (0)
        h = torch.cat([zero, h], dim=1)              # [B, 1 + L, C], step p at index p + 1
        for (cur, prev, ccur, cprev), cx, cc in zip(plan, self.conv_x, self.conv_c):
            x = torch.cat([h[:, prev], h[:, cur], c[:, cprev], c[:, ccur]], dim=2)
            w = torch.cat([cx.conv.weight[:, :, 0], cx.conv.weight[:, :, 1],
                           cc.conv.weight[:, :, 0], cc.conv.weight[:, :, 1]], dim=1)
            y = F.relu(x @ w.T + (cx.conv.bias + cc.conv.bias))
            h = torch.cat([zero, h[:, cur] + y], dim=1)  # layer i's steps, as the next reads
        return h[:, -1] @ self.out.weight[:, :, 0].T + self.out.bias

    def _plan(self, L: int) -> list:
        """Per layer, the steps p it is evaluated at and their taps p - d, as index tensors
        into the previous layer's outputs [padding, its steps...] and into the conditioning
        [padding, step 0, ..., step L-1] (the padding, index 0, stands for every step < 0)."""
        cache = self.__dict__.setdefault("_plans", {})
        if L not in cache:
            n = self.cfg.layers
            need = [[L - 1]]                          # steps evaluated at layer n, n-1, ...
            for i in reversed(range(1, n)):
                d = 2 ** i
                need.append(sorted({p for q in need[-1] for p in (q, q - d) if p >= 0}))
            need = need[::-1]                         # layer 0 (dilation 1) first
            plan, have = [], list(range(L))           # the steps the previous layer output
            for i, steps in enumerate(need):
                d = 2 ** i
                pos = {p: j + 1 for j, p in enumerate(have)}
                rows = ([pos[p] for p in steps], [pos.get(p - d, 0) for p in steps],
                        [p + 1 for p in steps], [max(p - d + 1, 0) for p in steps])
                # ordinary tensors even when first built under inference mode: training
                # indexes with them later and autograd keeps the indices for backward
                with torch.inference_mode(False):
                    plan.append(tuple(torch.tensor(r) for r in rows))
                have = steps
            cache[L] = plan
        return cache[L]

    def forward_conv(self, force: torch.Tensor, operator: torch.Tensor) -> torch.Tensor:
        """The same function as :meth:`forward` as convolutions over every step (reference)."""
        h = self.lift_x(force.transpose(1, 2))
        c = self.lift_c(operator.transpose(1, 2))
        for cx, cc in zip(self.conv_x, self.conv_c):
            h = h + F.relu(cx(h) + cc(c))
        return self.out(h[:, :, -1:]).squeeze(-1)

    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


def layers_for(window: int) -> int:
    return max(5, math.ceil(math.log2(max(window, 2))))


SPEC = LearnedSpec("tcn", "dilated causal TCN with operator conditioning "
                   "(Borovykh 2018)", ("torch", "onnx"), core=TCN,
                   config_for=lambda window: TCNConfig(layers=layers_for(window)))
