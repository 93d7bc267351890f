"""A two-state Gilbert-Elliott loss channel: the classic bursty-loss model (Gilbert 1960,
Elliott 1963), a loss model that is not driven by the SNR (``link.loss.model =
"gilbert-elliott"``; the UDP demo's ``--loss gilbert-elliott``)."""

from __future__ import annotations

import numpy as np


def gilbert_elliott(n: int, rng, p_gb: float = 0.002, p_bg: float = 0.3,
                    loss_good: float = 0.0, loss_bad: float = 0.5) -> np.ndarray:
    """[n] bool losses of a two-state Gilbert-Elliott channel that starts in the good state.

    Per packet the state moves good -> bad with ``p_gb`` and bad -> good with ``p_bg``, then
    the packet is lost with ``loss_good`` or ``loss_bad``. Drawn by sojourns (a good run is
    geometric in ``p_gb``, a bad run in ``p_bg``), so the cost is in the runs, not a Python
    loop over packets; the same chain as the per-packet recursion (tests compare the two)."""
    n = int(n)
    bad = np.zeros(n, bool)
    if n and p_gb > 0:
        t, first = 0, True
        # expected runs per packet, with room to spare; drawn in blocks until n is covered
        block = max(16, int(2.2 * n / (1.0 / p_gb + 1.0 / p_bg)))
        while t < n:
            good = rng.geometric(p_gb, block)
            if first:
                good[0] -= 1                # the first good run may be empty (bad at step 0)
                first = False
            runs = rng.geometric(p_bg, block)
            for g, b in zip(good.tolist(), runs.tolist()):
                t += g
                if t >= n:
                    break
                bad[t:t + b] = True
                t += b
                if t >= n:
                    break
    p = np.where(bad, loss_bad, loss_good)
    return rng.random(n) < p
