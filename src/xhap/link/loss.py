"""Loss models: which packets of a run are lost, one class each, registered by name
(``link.loss.model``) and used by every experiment that restores a loss pattern and by the
UDP demo's loss emulator.

* ``snr`` (default): the SNR-driven link of paper Sec. III (SNR process -> FEC -> PER ->
  Bernoulli), streamed (:func:`xhap.link.simulate.lost_steps`);
* ``gilbert-elliott``: a two-state Markov channel (``link.loss.p_gb`` ...), not driven by SNR;
* ``trace``: a recorded loss log (``link.loss.trace``), one 0/1 per packet.

A new model is one class with ``@LOSS_MODELS.register("name")`` in its own file (and one
import line in ``xhap/link/__init__.py``); a test registers a toy one and runs an experiment
with it. The experiments that search or sweep the mean SNR (min SNR, FEC models, MCS, burst,
capacity) need ``snr_driven``; the others take any model.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

from ..config import LinkConfig, rng_for
from ..errors import XhapError
from ..registry import Registry
from ..resources import require_memory
from .gilbert_elliott import gilbert_elliott
from .simulate import lost_steps


class LossModel(Protocol):
    """``lost_steps(steps, seed, stream, snr_db=None) -> sorted int64 steps`` of the packets
    lost among steps ``0 .. steps-1``; every random draw from ``(seed, stream)``.
    ``snr_driven``: ``snr_db`` (the mean SNR, dB) moves the losses; a model that is not
    ignores it. Built from the link config by ``from_config(link)``."""

    name: ClassVar[str]
    snr_driven: ClassVar[bool]

    @classmethod
    def from_config(cls, link: LinkConfig) -> LossModel: ...

    def lost_steps(self, steps: int, seed: int, stream: str,
                   snr_db: float | None = None) -> np.ndarray: ...


LOSS_MODELS: Registry = Registry("loss model", "link.loss.model")


def loss_model(link: LinkConfig) -> LossModel:
    """The configured loss model (``link.loss.model``)."""
    return LOSS_MODELS.get(link.loss.model).from_config(link)


@LOSS_MODELS.register("snr")
class SnrLoss:
    """The link model of paper Sec. III at mean SNR ``snr_db`` (required)."""

    snr_driven = True

    def __init__(self, link: LinkConfig):
        self.link = link

    @classmethod
    def from_config(cls, link):
        return cls(link)

    def lost_steps(self, steps, seed, stream, snr_db=None):
        if snr_db is None:
            raise XhapError("the snr loss model needs a mean SNR (snr_db)")
        return lost_steps(self.link, float(snr_db), int(steps), seed, stream)


@LOSS_MODELS.register("gilbert-elliott")
class GilbertElliottLoss:
    """Two-state Markov losses (:func:`~xhap.link.gilbert_elliott.gilbert_elliott`); the mean
    loss rate is ``(p_gb loss_bad + p_bg loss_good) / (p_gb + p_bg)``."""

    snr_driven = False

    def __init__(self, p_gb: float, p_bg: float, loss_good: float, loss_bad: float):
        self.p_gb, self.p_bg, self.loss_good, self.loss_bad = p_gb, p_bg, loss_good, loss_bad

    @classmethod
    def from_config(cls, link):
        c = link.loss
        return cls(c.p_gb, c.p_bg, c.loss_good, c.loss_bad)

    def mean_plr(self) -> float:
        return ((self.p_gb * self.loss_bad + self.p_bg * self.loss_good)
                / (self.p_gb + self.p_bg))

    def lost_steps(self, steps, seed, stream, snr_db=None):
        rng = rng_for(seed, "gilbert-elliott", stream)
        return np.flatnonzero(gilbert_elliott(int(steps), rng, self.p_gb, self.p_bg,
                                              self.loss_good, self.loss_bad)).astype(np.int64)


@LOSS_MODELS.register("trace")
class TraceLoss:
    """A recorded loss log: ``link.loss.trace`` is a text file with one 0/1 per packet
    (1 = lost; ``#`` comments and blank lines skipped), e.g. a packet capture's sequence gaps
    exported per packet. A run of ``steps`` packets reads the log from an offset drawn from
    ``(seed, stream)``, circularly (a log shorter than the run repeats; each seed sees
    another stretch of it)."""

    snr_driven = False

    def __init__(self, log: np.ndarray, path: str = ""):
        self.log, self.path = np.asarray(log, bool), path
        if self.log.size == 0:
            raise XhapError(f"{path or 'loss trace'}: no packets in the loss log")

    @classmethod
    def from_config(cls, link):
        return cls(read_loss_log(link.loss.trace), link.loss.trace)

    def lost_steps(self, steps, seed, stream, snr_db=None):
        n, steps = self.log.size, int(steps)
        start = int(rng_for(seed, "loss-trace", stream).integers(n))
        lost = np.flatnonzero(self.log)                     # positions in the log
        reps = -(-(start + steps) // n)                     # copies of the log the run spans
        pos = (lost[None, :] + n * np.arange(reps)[:, None]).ravel() - start
        return pos[(pos >= 0) & (pos < steps)].astype(np.int64)


def read_loss_log(path: str) -> np.ndarray:
    """[n] bool from a loss log (one 0 or 1 per line); one error line naming the file and
    line for anything else."""
    if not path:
        raise XhapError("link.loss.model = 'trace' needs link.loss.trace (a loss log file)")
    p = Path(path)
    if not p.is_file():
        raise XhapError(f"{p}: loss log not found")
    require_memory(40 * p.stat().st_size, f"reading the loss log {p}", "shorten it")
    out = []
    with open(p, encoding="utf-8-sig") as fh:
        for i, line in enumerate(fh, 1):
            t = line.split("#", 1)[0].strip()
            if not t:
                continue
            if t not in ("0", "1"):
                raise XhapError(f"{p}:{i}: expected 0 (received) or 1 (lost), got {t[:20]!r}")
            out.append(t == "1")
    return np.array(out, bool)
