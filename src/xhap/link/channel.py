"""The temporal SNR process (paper Sec. III-A), drawn once and reused at every mean SNR.

Default reading ``ar1``::

    SNR_t(dB) = mu + S_t + F_t
    S_t = rho S_{t-1} + sqrt(1 - rho^2) sigma_sh W_t,  S_0 ~ N(0, sigma_sh^2)   (stationary AR(1))
    F_t = 10 log10( (1/L) sum_i |h_{t,i}|^2 ),  |h_{t,i}|^2 ~ Exp(1)            (Rayleigh, Eq. 33)

S has stationary std sigma_sh and lag-1 correlation rho (Gudmundson's correlated shadowing);
fading is independent per packet and per diversity branch and is combined on the linear scale.

Literal reading ``literal`` (the paper's equation as printed)::

    SNR_0 = mu,  SNR_t = rho SNR_{t-1} + (1 - rho) Z_t,
    Z_t = S_t + F_t,  S_t ~ N(0, sigma_sh^2) iid

It decays from mu to E[Z] (about -1 dB) and its low-pass filter leaves ~1.3 dB of fluctuation,
so it cannot produce the deep fades that decide a 1e-5 PLR; it is kept for comparison only.

Both are affine in mu: ``SNR_t = a_t mu + x_t`` with ``a_t = 1`` (ar1) or ``rho^t`` (literal).
:class:`ChannelDraws` stores ``x_t`` and ``a_t`` together with the uniforms that decide each
packet's Bernoulli outcome, so a search over mu reuses the same random numbers (common random
numbers), which makes the loss count monotone in mu.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import LinkConfig, rng_for


@dataclass
class ChannelDraws:
    """Random part of a link realisation of ``n`` packet steps.

    Attributes:
        offset_db: [n] float32, x_t: SNR_t - a_t mu in dB.
        mu_gain: 1.0 (ar1) or [n] float64 array a_t (literal).
        uniform: [n] float64 in [0, 1); packet t is lost iff uniform[t] < PER_t.
    """

    offset_db: np.ndarray
    mu_gain: float | np.ndarray
    uniform: np.ndarray

    @property
    def n(self) -> int:
        return int(self.offset_db.shape[0])

    def snr_db(self, mu_db: float) -> np.ndarray:
        return self.mu_gain * mu_db + self.offset_db


def shadowing_ar1(rng: np.random.Generator, n: int, rho: float, sigma_db: float) -> np.ndarray:
    """[n] stationary AR(1) with std ``sigma_db`` and lag-1 correlation ``rho`` (float32)."""
    from scipy.signal import lfilter  # scipy.signal is slow to import: only when drawing

    w = rng.standard_normal(n, dtype=np.float32)
    if sigma_db == 0.0:
        return np.zeros(n, dtype=np.float32)
    s0 = np.float32(sigma_db) * w[0]
    b = np.float32(np.sqrt(1.0 - rho * rho) * sigma_db)
    if n == 1:
        return np.array([s0], dtype=np.float32)
    rest, _ = lfilter([b], [1.0, -rho], w[1:], zi=np.array([rho * s0], dtype=np.float32))
    out = np.empty(n, dtype=np.float32)
    out[0] = s0
    out[1:] = rest
    return out


def fading_db(rng: np.random.Generator, n: int, l_div: int | np.ndarray,
              fading: str = "rayleigh") -> np.ndarray:
    """[n] combined Rayleigh fading gain in dB: 10 log10 of the mean of L Exp(1) branch gains.

    ``l_div`` may be an [n] integer array (a different number of diversity copies per packet);
    branches beyond a packet's own count are drawn but ignored, so the draws for a given seed do
    not depend on the counts.
    """
    if fading == "none":
        return np.zeros(n, dtype=np.float32)
    lmax = int(np.max(l_div))
    e = rng.standard_exponential((lmax, n), dtype=np.float32)
    if np.isscalar(l_div) or np.ndim(l_div) == 0:
        g = e.sum(axis=0) / np.float32(lmax)
    else:
        l_arr = np.asarray(l_div)
        keep = np.arange(lmax)[:, None] < l_arr[None, :]
        g = np.where(keep, e, 0).sum(axis=0) / l_arr.astype(np.float32)
    with np.errstate(divide="ignore"):
        return (10.0 * np.log10(g)).astype(np.float32)


BYTES_PER_STEP = 40          # the draws of one step at their peak (fading branches, AR(1), u)


def max_steps(l_div: int = 3) -> int:
    """The most steps one call can draw: half the machine's memory (the draws of a call are
    held at once)."""
    import os

    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        mem = 8 << 30
    return int(0.5 * mem / (BYTES_PER_STEP + 4 * max(int(np.max(l_div)), 1)))


def check_memory(steps: int, l_div) -> None:
    limit = max_steps(l_div)
    if steps > limit:
        from ..errors import XhapError

        need = steps * (BYTES_PER_STEP + 4 * int(np.max(l_div))) / 2 ** 30
        raise XhapError(f"{steps:,} steps need about {need:,.0f} GiB of channel draws in one "
                        f"call; this machine allows at most {limit:,} steps per call")


def draw_channel(link: LinkConfig, steps: int, seed: int, stream: str | int = "link",
                 l_div: int | np.ndarray | None = None) -> ChannelDraws:
    """Draw the random part of ``steps`` packet transmissions from ``(seed, stream)``."""
    if steps <= 0:
        raise ValueError("steps must be positive")
    check_memory(steps, link.l_div if l_div is None else l_div)
    rng = rng_for(seed, "channel", stream)
    ldiv = link.l_div if l_div is None else l_div
    if link.snr_process == "ar1":
        s = shadowing_ar1(rng, steps, link.rho, link.sigma_sh_db)
        f = fading_db(rng, steps, ldiv, link.fading)
        offset = s + f
        gain: float | np.ndarray = 1.0
    elif link.snr_process == "literal":
        from scipy.signal import lfilter

        s = rng.standard_normal(steps, dtype=np.float32) * np.float32(link.sigma_sh_db)
        f = fading_db(rng, steps, ldiv, link.fading)
        z = (1.0 - link.rho) * (s.astype(np.float64) + f)
        # SNR_t = rho^t mu + sum_k rho^(t-k) (1-rho) Z_k  ->  offset is the filtered Z
        offset = lfilter([1.0], [1.0, -link.rho], z).astype(np.float32)
        t = np.arange(1, steps + 1, dtype=np.float64)
        gain = np.power(link.rho, t)
    else:
        raise ValueError(f"unknown snr_process {link.snr_process!r}")
    u = rng.random(steps)
    return ChannelDraws(offset_db=offset, mu_gain=gain, uniform=u)
