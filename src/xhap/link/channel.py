"""The random part of a link realisation, drawn once and reused at every mean SNR.

The SNR process itself (``ar1``, the default, or the paper's ``literal`` equation) is a
registered :class:`~xhap.link.snr_process.SnrProcess`; fading is Rayleigh per packet and per
diversity branch, combined on the linear scale (Eq. 33), or none. Every process is affine in
mu, ``SNR_t = a_t mu + x_t``: :class:`ChannelDraws` stores ``x_t`` and ``a_t`` together with
the uniforms that decide each packet's Bernoulli outcome, so a search over mu reuses the same
random numbers (common random numbers), which makes the loss count monotone in mu.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import LinkConfig, seed_sequence
from .snr_process import process_for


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
    # the steps these draws are of, where they are a subset (the candidates of a streamed
    # search); None: steps 0 .. n-1
    index: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.offset_db.shape[0])

    def snr_db(self, mu_db: float) -> np.ndarray:
        return self.mu_gain * mu_db + self.offset_db

    def take(self, keep: np.ndarray, start: int = 0) -> ChannelDraws:
        """The draws at positions ``keep`` (their steps offset by ``start``)."""
        idx = (np.asarray(keep, np.int64) + start) if self.index is None else self.index[keep]
        gain = self.mu_gain if np.ndim(self.mu_gain) == 0 else self.mu_gain[keep]
        return ChannelDraws(self.offset_db[keep], gain, self.uniform[keep], idx)

    @staticmethod
    def concat(parts: list[ChannelDraws]) -> ChannelDraws:
        gain = parts[0].mu_gain if np.ndim(parts[0].mu_gain) == 0 else np.concatenate(
            [p.mu_gain for p in parts])
        index = None if all(p.index is None for p in parts) else np.concatenate(
            [p.index for p in parts])       # None: consecutive pieces from step 0
        return ChannelDraws(np.concatenate([p.offset_db for p in parts]), gain,
                            np.concatenate([p.uniform for p in parts]), index)


class _Streams:
    """One child generator per random quantity (shadowing normals, each diversity branch's
    exponentials, the Bernoulli uniforms, the literal reading's normals), so that drawing in
    chunks consumes each stream in the same order as drawing at once: a chunked run equals
    the unchunked one bit for bit, for any chunk size.

    Segment 0 of a run draws from ``(seed, "channel", stream)``; segment ``j > 0`` from its own
    child ``(seed, "channel", stream, "segment", j)``, so any segment can be drawn without the
    ones before it (the unit a run is split into across workers)."""

    def __init__(self, seed: int, stream: str | int, lmax: int, segment: int = 0):
        root = (seed_sequence(seed, "channel", stream) if segment == 0 else
                seed_sequence(seed, "channel", stream, "segment", int(segment)))
        kids = root.spawn(3 + lmax)
        gen = [np.random.Generator(np.random.PCG64(k)) for k in kids]
        self.shadow, self.uniform, self.normal, self.branch = gen[0], gen[1], gen[2], gen[3:]


def segments(begin: int, steps: int, size: int) -> list[tuple[int, int]]:
    """The (first step, steps) of the segment pieces that cover ``begin .. begin+steps-1``
    for segments of ``size`` steps (pieces of one segment: its first and last may be cut)."""
    out, t, end = [], int(begin), int(begin) + int(steps)
    while t < end:
        n = min(end, (t // size + 1) * size) - t
        out.append((t, n))
        t += n
    return out


def fading_db(branches, n: int, l_div: int | np.ndarray, fading: str = "rayleigh",
              lmax: int | None = None) -> np.ndarray:
    """[n] combined Rayleigh fading gain in dB: 10 log10 of the mean of L Exp(1) branch gains.

    ``branches``: one generator per branch (at least ``max(l_div)``). ``l_div`` may be an [n]
    integer array (a different number of copies per packet); branches beyond a packet's own
    count are drawn but ignored, so the draws for a given seed do not depend on the counts.
    ``lmax``: the branches to draw (default ``max(l_div)``; a chunk of a longer run passes the
    run's, so that every chunk advances every branch's generator).
    """
    if fading == "none":
        return np.zeros(n, dtype=np.float32)
    lmax = int(np.max(l_div)) if lmax is None else int(lmax)
    g = np.zeros(n, dtype=np.float32)
    scalar = np.isscalar(l_div) or np.ndim(l_div) == 0
    counts = int(l_div) if scalar else np.asarray(l_div)
    for i in range(lmax):
        e = branches[i].standard_exponential(n, dtype=np.float32)   # drawn whatever counts
        if scalar:
            if i < counts:
                g += e
        else:
            g += np.where(counts > i, e, np.float32(0))
    g /= np.float32(counts) if scalar else counts.astype(np.float32)
    with np.errstate(divide="ignore"):
        return (np.float32(10.0) * np.log10(g)).astype(np.float32)


CHUNK = 1 << 20      # packet steps per chunk: ~30 MB of draws at L_div = 3


def stream_channel(link: LinkConfig, steps: int, seed: int, stream: str | int = "link",
                   l_div: int | np.ndarray | None = None, chunk: int = CHUNK,
                   progress: bool = False, begin: int = 0):
    """The random part of ``steps`` packet transmissions from ``(seed, stream)``, in chunks.

    Yields ``(start, ChannelDraws)`` for steps ``start .. start + draws.n - 1``; memory is one
    chunk whatever ``steps`` is. Within a segment (``link.segment_steps`` steps) every state
    (the AR(1) filter's, the literal reading's, each generator's) carries across chunks, so
    concatenating the chunks gives exactly :func:`draw_channel`, for any ``chunk``. A segment
    starts afresh from its own seed (the stationary start S_0 ~ N(0, sigma^2); the literal
    reading from SNR_0 = mu): the pieces of a run can be drawn apart, on several workers, and
    equal the whole. ``begin``: the first step (a segment boundary). ``l_div`` as a [steps]
    array (for steps ``begin ..``) is sliced per chunk. ``progress``: a progress bar on stderr
    (tqdm) for runs of more than one chunk.
    """
    if steps <= 0:
        raise ValueError("steps must be positive")
    if chunk <= 0:
        raise ValueError("chunk must be positive")
    if begin % link.segment_steps:
        raise ValueError(f"begin ({begin}) must be a multiple of link.segment_steps")
    ldiv = link.l_div if l_div is None else l_div
    per_step = not (np.isscalar(ldiv) or np.ndim(ldiv) == 0)
    lmax = max(int(np.max(ldiv)), 1)
    bar = None
    if progress and steps > chunk:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", unit_scale=True, desc="link", leave=False)
    for first, n_seg in segments(begin, steps, link.segment_steps):
        rng = _Streams(seed, stream, lmax, first // link.segment_steps)
        state: list = [None]                    # the AR(1) / literal filter state
        for local in range(0, n_seg, chunk):
            n = min(chunk, n_seg - local)
            a = first + local - begin
            lc = ldiv[a:a + n] if per_step else ldiv
            yield first + local, _chunk(link, rng, state, local, n, lc, lmax)
            if bar is not None:
                bar.update(n)
    if bar is not None:
        bar.close()


def _chunk(link: LinkConfig, rng: _Streams, state: list, local: int, n: int, lc,
           lmax: int) -> ChannelDraws:
    """The draws of steps ``local .. local+n-1`` of a segment; ``state[0]`` carries the
    process's filter state from the previous chunk (None at the segment's start)."""
    f = fading_db(rng.branch, n, lc, link.fading, lmax)
    offset, gain = process_for(link).draw(link, rng, state, local, n, f)
    return ChannelDraws(offset_db=offset, mu_gain=gain, uniform=rng.uniform.random(n))


BYTES_PER_STEP = 40          # the draws of one step at their peak (fading branches, AR(1), u)


def max_steps(l_div: int = 3) -> int:
    """The most steps one in-memory call can draw: half the machine's memory (the streaming
    paths, :func:`stream_channel`, have no such limit)."""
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
    """Draw the random part of ``steps`` packet transmissions from ``(seed, stream)`` at once
    (one chunk of :func:`stream_channel`; the experiments that need the whole loss pattern in
    memory use this)."""
    if steps <= 0:
        raise ValueError("steps must be positive")
    check_memory(steps, link.l_div if l_div is None else l_div)
    parts = [d for _, d in stream_channel(link, steps, seed, stream, l_div, chunk=steps)]
    return parts[0] if len(parts) == 1 else ChannelDraws.concat(parts)
