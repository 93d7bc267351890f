"""The temporal SNR processes (paper Sec. III-A), one class each, registered by name
(``link.snr_process``).

Every process is affine in the mean SNR: ``SNR_t = a_t mu + x_t``. :meth:`SnrProcess.draw`
returns the random part ``x_t`` and the gain ``a_t`` of a chunk of steps, so that a search over
mu reuses the same draws (common random numbers) and the loss count is monotone in mu. A new
process is one class here (or in its own file) with ``@SNR_PROCESSES.register("name")``.
"""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np

from ..config import LinkConfig
from ..registry import Registry


class SnrProcess(Protocol):
    """One chunk of the process: ``draw(link, rng, state, local, n, fade_db) -> (offset_db
    [n] float32, mu_gain)`` for steps ``local .. local+n-1`` of a segment.

    ``rng`` holds one generator per random quantity (``shadow``, ``normal``; the fading and
    the Bernoulli uniforms are drawn by the caller); ``state[0]`` carries the filter state
    from the previous chunk (None at a segment's start) and must be updated, so that chunks
    concatenate to the unchunked draw bit for bit. ``fade_db``: [n] combined fading in dB.
    ``mu_gain``: 1.0, or an [n] float64 array. ``stationary``: the process has the stationary
    marginal that :func:`xhap.link.ber.analytic_plr` integrates (mu + N(0, sigma^2) + fading).
    """

    name: ClassVar[str]
    stationary: ClassVar[bool]

    def draw(self, link: LinkConfig, rng, state: list, local: int, n: int,
             fade_db: np.ndarray) -> tuple[np.ndarray, float | np.ndarray]: ...


SNR_PROCESSES: Registry = Registry("SNR process", "link.snr_process")


@SNR_PROCESSES.register("ar1")
class Ar1:
    """The default reading::

        SNR_t(dB) = mu + S_t + F_t
        S_t = rho S_{t-1} + sqrt(1 - rho^2) sigma_sh W_t,  S_0 ~ N(0, sigma_sh^2)

    S has stationary std sigma_sh and lag-1 correlation rho (Gudmundson's correlated
    shadowing)."""

    stationary = True

    def draw(self, link, rng, state, local, n, fade_db):
        from scipy.signal import lfilter  # scipy.signal is slow to import: only when drawing

        rho, sig = link.rho, link.sigma_sh_db
        zi = state[0]
        b = np.float32(np.sqrt(1.0 - rho * rho) * sig)
        w = rng.shadow.standard_normal(n, dtype=np.float32)
        if sig == 0.0:
            s = np.zeros(n, dtype=np.float32)
        elif zi is None:                        # S_0 ~ N(0, sigma^2): the stationary start
            s = np.empty(n, dtype=np.float32)
            s[0] = np.float32(sig) * w[0]
            zi = np.array([rho * s[0]], dtype=np.float32)
            if n > 1:
                s[1:], zi = lfilter([b], [1.0, -rho], w[1:], zi=zi)
        else:
            s, zi = lfilter([b], [1.0, -rho], w, zi=zi)
        state[0] = zi
        # (lfilter may hand back float64 from a carried state: round S first, as a
        # single draw does, so that chunks add in float32 exactly like it)
        return s.astype(np.float32, copy=False) + fade_db, 1.0


@SNR_PROCESSES.register("literal")
class Literal:
    """The paper's equation as printed::

        SNR_0 = mu,  SNR_t = rho SNR_{t-1} + (1 - rho) Z_t,  Z_t = S_t + F_t,  S_t iid N(0, s^2)

    It decays from mu to E[Z] (about -1 dB) and its low-pass filter leaves ~1.3 dB of
    fluctuation, so it cannot produce the deep fades that decide a 1e-5 PLR; kept for
    comparison only."""

    stationary = False

    def draw(self, link, rng, state, local, n, fade_db):
        from scipy.signal import lfilter

        rho, sig = link.rho, link.sigma_sh_db
        zi = state[0]
        sh = rng.normal.standard_normal(n, dtype=np.float32) * np.float32(sig)
        z = (1.0 - rho) * (sh.astype(np.float64) + fade_db)
        # SNR_t = rho^t mu + sum_k rho^(t-k) (1-rho) Z_k  ->  offset is the filtered Z
        y, zi = lfilter([1.0], [1.0, -rho], z, zi=np.zeros(1) if zi is None else zi)
        state[0] = zi
        gain = np.power(rho, np.arange(local + 1, local + n + 1, dtype=np.float64))
        return y.astype(np.float32), gain


def process_for(link: LinkConfig) -> SnrProcess:
    return SNR_PROCESSES.get(link.snr_process)()
