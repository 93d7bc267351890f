"""Loss models: which packets of a run are lost, one class each, registered by name
(``link.loss.model``) and used by every experiment that restores a loss pattern and by the
UDP demo's loss emulator.

* ``snr`` (default): the SNR-driven link of paper Sec. III (SNR process -> FEC -> PER ->
  Bernoulli), streamed (:func:`xhap.link.simulate.lost_steps`);
* ``gilbert-elliott``: a two-state Markov channel (``link.loss.p_gb`` ...), not driven by SNR;
* ``trace``: a recorded loss log (``link.loss.trace``), one 0/1 per packet.

A new model is one class (a :class:`LossModel`) with ``@LOSS_MODELS.register("name")`` in its
own file (and one import line in ``xhap/link/__init__.py``), or in another package an entry
point of the group ``xhap.loss_models`` (:mod:`xhap.plugins`); its constructor's keywords are
set in ``[link.loss.NAME]``. A test registers a toy one and runs an experiment with it. The
experiments that search or sweep the mean SNR (min SNR, FEC models, MCS, burst,
capacity) need ``snr_driven``; the others take any model.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..config import LinkConfig, rng_for
from ..configschema import check_scalar
from ..errors import ConfigError, XhapError
from ..registry import Registry
from ..resources import require_memory
from .gilbert_elliott import gilbert_elliott
from .simulate import lost_steps


class LossModel:
    """The base of every loss model (``xhap.api.LossModel``):
    ``lost_steps(steps, seed, stream, snr_db=None) -> sorted int64 steps`` of the packets
    lost among steps ``0 .. steps-1``; every random draw from ``(seed, stream)``.
    ``snr_driven``: ``snr_db`` (the mean SNR, dB) moves the losses; a model that is not
    ignores it. Its parameters are its constructor's keywords, set in its own table
    ``[link.loss.NAME]`` (:meth:`from_config`; the built-ins override it and read the flat
    keys of ``[link.loss]`` instead, and a table for one is refused)."""

    name: ClassVar[str] = ""
    snr_driven: ClassVar[bool] = False

    @classmethod
    def from_config(cls, link: LinkConfig) -> LossModel:
        return build(cls, link.loss.table(cls.name), f"link.loss.{cls.name}")

    def lost_steps(self, steps: int, seed: int, stream: str,
                   snr_db: float | None = None) -> np.ndarray:
        raise NotImplementedError


LOSS_MODELS: Registry = Registry("loss model", "link.loss.model", "xhap.loss_models")


def loss_model(link: LinkConfig) -> LossModel:
    """The configured loss model (``link.loss.model``); a table ``[link.loss.NAME]`` that
    names no loss model is one ConfigError line."""
    for name, _ in link.loss.components:
        if name not in LOSS_MODELS:
            raise ConfigError(f"link.loss.{name}", f"no loss model is named {name!r} "
                                                   f"(known: {', '.join(LOSS_MODELS.names())})")
        if "from_config" in vars(LOSS_MODELS.get(name)):     # a built-in: its keys are flat
            raise ConfigError(f"link.loss.{name}", f"the {name} model reads the keys of "
                                                   f"[link.loss] itself, not a table of its own")
    return LOSS_MODELS.get(link.loss.model).from_config(link)


def build(cls, params: dict, where: str):
    """``cls(**params)``, each key checked against the constructor (unknown keys, and values of
    another type than the keyword's default, are one ConfigError line naming ``where.key``)."""
    sig = inspect.signature(cls.__init__)
    known = {p.name: p for p in sig.parameters.values() if p.name != "self"
             and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    for k, v in params.items():
        if k not in known:
            raise ConfigError(f"{where}.{k}",
                              f"unknown key (known: {', '.join(known) or 'none'})")
        d = known[k].default
        if d is not inspect.Parameter.empty and d is not None:
            want = float if isinstance(d, float) else type(d)
            params[k] = check_scalar(f"{where}.{k}", v, want, {})
    missing = [n for n, p in known.items() if p.default is inspect.Parameter.empty
               and n not in params]
    if missing:
        raise ConfigError(f"{where}.{missing[0]}", "required (no default)")
    return cls(**params)


@LOSS_MODELS.register("snr")
class SnrLoss(LossModel):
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
class GilbertElliottLoss(LossModel):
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
class TraceLoss(LossModel):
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
