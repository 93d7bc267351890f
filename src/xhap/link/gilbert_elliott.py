"""A two-state Gilbert-Elliott loss channel: the classic bursty-loss model, an alternative to
the SNR-driven link for the loss emulator of the UDP demo (``--loss gilbert-elliott``)."""

from __future__ import annotations

import numpy as np


def gilbert_elliott(n: int, rng, p_gb: float = 0.002, p_bg: float = 0.3,
                    loss_good: float = 0.0, loss_bad: float = 0.5) -> np.ndarray:
    """[n] bool losses of a two-state Gilbert-Elliott channel."""
    bad = False
    out = np.zeros(n, bool)
    u = rng.random((n, 2))
    for i in range(n):
        bad = (u[i, 0] >= p_bg) if bad else (u[i, 0] < p_gb)
        out[i] = u[i, 1] < (loss_bad if bad else loss_good)
    return out
