"""One configuration schema for every parameter, with the paper's values as defaults.

A config file is TOML with one table per section (``[link]``, ``[coverage]``, ...) and a top-level
``seed``. Loading validates every key: an unknown key, a wrong type or an out-of-range value
raises :class:`~xhap.errors.ConfigError` naming the dotted key. ``xhap config show`` prints the
defaults (``Config().to_toml()``).

Every random draw in the project flows from ``Config.seed`` through :func:`seed_sequence`.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import configschema
from .activities import ACTIVITIES
from .config_link import (  # noqa: F401  (the link sections, re-exported)
    MCS_BITS,
    CodecConfig,
    CoverageConfig,
    FecConfig,
    LinkConfig,
    LoopConfig,
    LossConfig,
    SearchConfig,
    TeleopConfig,
    parse_mcs,
)
from .configschema import bounds as _range
from .configschema import choice as _choice
from .configschema import merge as _merge
from .configschema import to_dict, to_toml, undot
from .errors import ConfigError, XhapError
from .recipes import BASES, OUTPUTS, QUICK, RECIPES  # noqa: F401


@dataclass(frozen=True)
class DataConfig:
    """Haptic traces, splits and windows (paper Sec. V-A)."""

    # the built-in world: "virtual" (forces rendered from the device position, the paper's
    # Phantom Omni regime) or "robot" (a compliant follower with a force sensor)
    world: str = field(default="virtual", metadata=_choice("virtual", "robot"))
    device: str = field(default="omni", metadata=_choice("omni", "falcon"))   # virtual world
    # the virtual world's scene profile (docs/data.md, "Profiles"): "stiff-contact" (the
    # paper's regime: specified stiffness, sustained contact) or "light-contact" (the world of
    # releases before 2026-12-16: CHAI3D's stable stiffness, brief contacts)
    profile: str = field(default="stiff-contact",
                         metadata=_choice("stiff-contact", "light-contact"))
    activities: tuple[str, ...] = field(default=ACTIVITIES)
    # four per activity: two to train, one to select (early stopping, best epoch, --model
    # best), one to report (docs/data.md)
    repetitions: int = field(default=4, metadata=_range(1, 100))
    duration_s: float = field(default=120.0, metadata=_range(1.0, 3600.0))
    trim_head: int = field(default=10_000, metadata=_range(0, 10**8))
    trim_tail: int = field(default=10_000, metadata=_range(0, 10**8))
    # the selection part (model selection only) and the reported part; test_repetitions
    # empty: report on the selection repetitions (a two-way split, flagged)
    val_repetitions: tuple[int, ...] = field(default=(2,))
    test_repetitions: tuple[int, ...] = field(default=(3,))
    # a dataset folder or dataset.toml (docs/data.md); empty: the built-in simulated dataset
    source: str = ""
    rate_hz: float = field(default=1000.0, metadata=_range(1.0, 1e6))   # of a source dataset
    source_trim_head_s: float = field(default=0.0, metadata=_range(0.0, 1e6))
    source_trim_tail_s: float = field(default=0.0, metadata=_range(0.0, 1e6))
    # an activity with one session: this share of its end validates (split by time)
    time_split_fraction: float = field(default=0.25, metadata=_range(0.05, 0.95))
    # L for training new models and for the receivers that take any window; a trained model
    # always runs with the window of its weights manifest
    window: int = field(default=20, metadata=_range(2, 10_000))
    cache_dir: str = ""
    # physical bounds every loaded recording is checked against, in SI (xhap.traces.bounds,
    # docs/data.md "Physical bounds": wide margins over the modelled devices, our choice)
    max_force_n: float = field(default=100.0, metadata=_range(0.0, 1e6, lo_open=True))
    max_position_m: float = field(default=2.0, metadata=_range(0.0, 1e4, lo_open=True))
    max_velocity_mps: float = field(default=20.0, metadata=_range(0.0, 1e4, lo_open=True))
    max_duration_s: float = field(default=86_400.0, metadata=_range(1.0, 1e8))

    def validate(self, prefix: str) -> None:
        for a in self.activities:
            if a not in ACTIVITIES:
                raise ConfigError(f"{prefix}.activities", f"unknown activity {a!r} "
                                  f"(known: {', '.join(ACTIVITIES)})")
        if not self.activities:
            raise ConfigError(f"{prefix}.activities", "must not be empty")
        for key in ("val_repetitions", "test_repetitions"):
            for r in getattr(self, key):
                if not 0 <= r < self.repetitions:
                    raise ConfigError(f"{prefix}.{key}", f"repetition {r} outside 0.."
                                      f"{self.repetitions - 1} (data.repetitions = "
                                      f"{self.repetitions})")
        both = set(self.val_repetitions) & set(self.test_repetitions)
        if both:
            raise ConfigError(f"{prefix}.test_repetitions", f"repetition {min(both)} is also "
                              f"in data.val_repetitions: selection would see the reported data")
        if len(set(self.val_repetitions) | set(self.test_repetitions)) >= self.repetitions:
            raise ConfigError(f"{prefix}.val_repetitions", "with data.test_repetitions leaves "
                              "no repetition for training")


@dataclass(frozen=True)
class TrainConfig:
    """Training recipe (paper Sec. V-A; docs/estimators.md). The defaults are the ``tuned``
    recipe of :data:`RECIPES`; ``recipe = "paper"`` selects the paper's."""

    recipe: str = field(default="tuned", metadata=_choice(*RECIPES))
    epochs: int = field(default=20, metadata=_range(1, 10_000))
    batch_size: int = field(default=128, metadata=_range(1, 1 << 20))
    lr: float = field(default=3e-3, metadata=_range(0.0, 1.0, lo_open=True))
    lr_step: int = field(default=10, metadata=_range(1, 10_000))
    lr_gamma: float = field(default=0.5, metadata=_range(0.0, 1.0, lo_open=True))
    # rollout length H of scheduled teacher forcing (1: one-step targets; docs/estimators.md)
    horizon: int = field(default=10, metadata=_range(1, 1000))
    windows_per_epoch: int = field(default=20_000, metadata=_range(0, 10**9))
    val_windows: int = field(default=20_000, metadata=_range(0, 10**9))
    patience: int = field(default=4, metadata=_range(1, 10_000))
    lambda_mse: float = field(default=1.0, metadata=_range(0.0, 1e6))
    lambda_rel: float = field(default=0.0, metadata=_range(0.0, 1e6))
    tau: float = field(default=0.01, metadata=_range(0.0, 1e3))
    # what a learned model's output means: "absolute" force (paper, Eq. 26) or "delta", the
    # change from the last received force (xhap.estimators.base.Normalized)
    output: str = field(default="delta", metadata=_choice(*OUTPUTS))
    # what a delta output is added to (BASES): "auto" fits ridge and takes whichever of ridge
    # and zoh has the lower selection score (xhap.training.selection); the trained model
    # starts as that receiver (a zero correction) and is kept only where it beats it on the
    # selection split
    base: str = field(default="auto", metadata=_choice(*BASES))
    # weight of rollout step h in the loss, decay^(h-1) (normalised): the probability that a
    # burst lasts h samples when bursts end with probability 1 - decay each step; 1: equal
    horizon_decay: float = field(default=0.7, metadata=_range(0.0, 1.0, lo_open=True))
    grad_clip: float = field(default=1.0, metadata=_range(0.0, 1e6))
    # an exponential moving average of the weights, updated after every step with this decay
    # (0: none); selection scores, and training keeps, the average (Polyak averaging)
    ema: float = field(default=0.0, metadata=_range(0.0, 1.0, hi_open=True))
    threads: int = field(default=0, metadata=_range(0, 1024))
    ridge_alpha: float = field(default=1.0, metadata=_range(0.0, 1e12))
    # wall-time cap per model (minutes; 0: none): whichever of the epochs and this ends first
    budget_min: float = field(default=0.0, metadata=_range(0.0, 1e6))
    # "mirror": each training window turned by a random symmetry of the horizontal plane (x, y
    # swapped and/or signs flipped, force and operator alike; z, the gravity axis, kept):
    # xhap.training.augment
    augment: str = field(default="none", metadata=_choice("none", "mirror"))

    def validate(self, prefix: str) -> None:
        if self.output == "absolute" and self.base not in ("auto", "none"):
            raise ConfigError(f"{prefix}.base", f"output 'absolute' predicts the force itself; "
                              f"it takes base 'none' (or 'auto'), not {self.base!r}")
        if self.output == "delta" and self.base == "none":
            raise ConfigError(f"{prefix}.base", "output 'delta' needs a base receiver "
                              "('zoh', 'ridge' or 'auto')")


def with_recipe(raw: dict[str, Any], base: dict[str, Any] | None = None) -> dict[str, Any]:
    """``raw`` (a nested config dict) with its ``train.recipe`` expanded: the recipe's keys
    under the ones ``raw`` gives explicitly (``base``: the values they replace)."""
    train = raw.get("train")
    if not isinstance(train, dict) or "recipe" not in train:
        return raw
    preset = RECIPES.get(train["recipe"])
    if preset is None:
        return raw                              # the schema names the unknown recipe
    return {**raw, "train": {**(base or {}), **preset, **train}}


@dataclass(frozen=True)
class RestorationConfig:
    """The restoration thresholds T_thr (N): ``thresholds`` is the grid, every value any
    experiment may use; each experiment takes its own from it (validated: a pick off the grid
    is one ConfigError line). The min-SNR search computes ``min_snr`` (paper mode) and
    ``deployable`` (deployable mode); ``headline`` (what the report's tables and sentences
    quote; the paper's 0.1 N) and ``coverage`` (coverage and FEC-model distances) are read off
    that curve, so they must be among ``min_snr``; ``capacity``, ``mcs`` and ``burst`` restore
    at their own points of the grid. Table II's restoration columns are the paper's
    definition of that table (0.05 N and 10 % relative: :data:`xhap.metrics.TABLE_THRESHOLDS`)."""

    thresholds: tuple[float, ...] = field(default=(0.05, 0.1, 0.2, 0.3, 0.5, 0.8),
                                          metadata=_range(0.0, 100.0, lo_open=True))
    min_snr: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3)
    deployable: tuple[float, ...] = (0.1,)
    headline: float = 0.1
    coverage: float = 0.1
    capacity: float = 0.1
    mcs: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5, 0.8)
    burst: tuple[float, ...] = (0.1, 0.2)
    # deep into a burst, hand over from the receiver to the hold (xhap.handover):
    # "auto" (n, m chosen per receiver on the selection split), "none", or "N" (after N
    # losses, blended over handover_blend samples)
    handover: str = "auto"
    handover_blend: int = field(default=0, metadata=_range(0, 10**6))

    def validate(self, prefix: str) -> None:
        h = self.handover
        if h not in ("auto", "none") and not (h.isdigit() and h.isascii()):
            raise ConfigError(f"{prefix}.handover", f'must be "auto", "none" or a number of '
                              f'losses such as "10", got {h!r}')
        grid = set(self.thresholds)
        for key in ("min_snr", "deployable", "mcs", "burst", "capacity"):
            v = getattr(self, key)
            off = [t for t in (v if isinstance(v, tuple) else (v,)) if t not in grid]
            if off:
                raise ConfigError(f"{prefix}.{key}", f"{off[0]:g} is not on the threshold grid "
                                  f"{prefix}.thresholds = {list(self.thresholds)}")
            if isinstance(v, tuple) and not v:
                raise ConfigError(f"{prefix}.{key}", "needs at least one threshold")
        for key in ("headline", "coverage"):
            if getattr(self, key) not in self.min_snr:
                raise ConfigError(f"{prefix}.{key}", f"{getattr(self, key):g} is read off the "
                                  f"min-SNR curve: it must be one of {prefix}.min_snr = "
                                  f"{list(self.min_snr)}")


# [train] keys that no longer exist, and why (a config file that sets one is refused)
REMOVED = {"init": "the pretrained start was dropped; training starts from random weights"}

# the threshold keys of [experiments] before [restoration] existed, and where they went
MOVED = {"thresholds": "min_snr", "deployable_thresholds": "deployable",
         "coverage_threshold": "coverage", "headline_threshold": "headline",
         "mcs_thresholds": "mcs", "burst_thresholds": "burst",
         "capacity_threshold": "capacity"}


@dataclass(frozen=True)
class ExperimentsConfig:
    """The paper's experiments (Sec. VI); ``xhap reproduce --quick`` shrinks them."""

    # estimator names (xhap models); empty: every registered estimator, in registry order
    estimators: tuple[str, ...] = ()
    steps: int = field(default=1_000_000, metadata=_range(1000, 10**10))
    seeds: int = field(default=3, metadata=_range(1, 1000))
    sweep_steps: int = field(default=200_000, metadata=_range(1000, 10**10))
    tol_db: float = field(default=0.1, metadata=_range(1e-4, 5.0))
    min_snr_mcs: tuple[str, ...] = ("qpsk:0.602", "16qam:0.658")
    deployable: bool = True
    mcs_list: tuple[str, ...] = ("qpsk:0.602", "16qam:0.378", "16qam:0.658")
    mcs_snrs_db: tuple[float, ...] = (20.0, 30.0)
    burst_lengths: tuple[int, ...] = field(default=(1, 2, 3, 4, 5, 6, 7, 8, 9, 10),
                                           metadata=_range(1, 10_000))
    burst_snrs_db: tuple[float, ...] = (20.0, 30.0)
    # users dropped in a UMa cell, each with the fewest diversity copies that meet the target
    # at its SNR (experiments.capacity; docs/experiments.md)
    capacity_model: str = field(default="uma-drops", metadata=_choice("uma-drops"))
    capacity_bandwidths_mhz: tuple[float, ...] = field(
        default=(1.0, 2.0, 5.0, 10.0, 15.0, 20.0), metadata=_range(0.01, 1000.0))
    # cell radii of the drops (the same draws at each): 250 m is about the equal-area disc of a
    # hexagonal UMa cell of ISD 500 m (TR 38.901 Table 7.2-1: 262 m); at 1000 m the link budget
    # (coverage) leaves under a tenth of the users above the baseline's 3-copy minimum SNR
    capacity_radii_m: tuple[float, ...] = field(
        default=(150.0, 250.0, 400.0, 600.0, 800.0, 1000.0, 1200.0),
        metadata=_range(10.0, 1e5))
    capacity_users: int = field(default=150, metadata=_range(1, 10**6))
    capacity_drops: int = field(default=20, metadata=_range(1, 10**5))
    stream_samples: int = field(default=0, metadata=_range(0, 10**9))
    # Table II's latency columns: batch-1 calls per model (xhap bench latency measures more)
    latency_calls: int = field(default=500, metadata=_range(1, 10**7))
    # error against the steps since the last packet: bursts from every N-th test window (0: off)
    horizon_stride: int = field(default=250, metadata=_range(0, 10**7))
    # reproduce on a user dataset without --weights-dir trains every learned model first, each
    # for at most this many minutes (and fits the fitted ones)
    train_budget_min: float = field(default=10.0, metadata=_range(0.0, 1e6))
    workers: int = field(default=0, metadata=_range(0, 1024))

    def validate(self, prefix: str) -> None:
        # estimator names are checked where they are resolved (xhap.estimators.resolve)
        for key in ("min_snr_mcs", "mcs_list"):
            for item in getattr(self, key):
                parse_mcs(item, f"{prefix}.{key}")


@dataclass(frozen=True)
class ExecutorConfig:
    """Where ``xhap link plr`` and ``xhap link min-snr`` run the segments of a long run and
    the seeds of a search, and ``xhap evaluate`` the parts of its receivers' scores:
    ``workers`` local processes (1: in this process; 0: one per core)
    or a Dask scheduler (``tcp://HOST:PORT``; needs the ``cluster`` extra). Any choice gives
    the same numbers (for ``evaluate``: those of a one-thread serial run; docs/benchmarks.md,
    "Scale-out"). ``xhap reproduce`` uses ``experiments.workers`` and ``--scheduler``."""

    workers: int = field(default=1, metadata=_range(0, 4096))
    scheduler: str = ""


@dataclass(frozen=True)
class ComputeConfig:
    """Where torch runs (:mod:`xhap.compute`; ``--device``), torch's CPU threads (0: one per
    core) and the score cache (:mod:`xhap.score_cache`). On the CPU results do not depend on
    them; on an accelerator they agree to float rounding."""

    device: str = field(default="auto", metadata=_choice("auto", "cpu", "cuda", "mps"))
    threads: int = field(default=0, metadata=_range(0, 1024))
    cache: bool = True


@dataclass(frozen=True)
class Config:
    """The whole configuration. ``seed`` is the root of every random draw."""

    seed: int = field(default=2025, metadata=_range(0, 2**63 - 1))
    link: LinkConfig = field(default_factory=LinkConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    coverage: CoverageConfig = field(default_factory=CoverageConfig)
    data: DataConfig = field(default_factory=DataConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    experiments: ExperimentsConfig = field(default_factory=ExperimentsConfig)
    restoration: RestorationConfig = field(default_factory=RestorationConfig)
    codec: CodecConfig = field(default_factory=CodecConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    compute: ComputeConfig = field(default_factory=ComputeConfig)

    def replace(self, **changes) -> Config:
        """Return a validated copy; nested sections accept dotted keys ``"link.rho"``.
        A ``train.recipe`` change sets that recipe's keys (under the other changes)."""
        ch = undot(changes)
        base = to_dict(self)
        ch = with_recipe(ch, base["train"])
        return from_dict(_merge(base, ch))

    def to_toml(self) -> str:
        return to_toml(self)


def seed_sequence(seed: int, *stream: int | str) -> np.random.SeedSequence:
    """A child seed for a named stream: the same ``(seed, stream)`` always gives the same draws.

    Strings are hashed stably (not with ``hash()``, which is salted per process).
    """
    words = [int(seed)]
    for s in stream:
        if isinstance(s, str):
            words.extend(s.encode("utf-8"))
            words.append(0x5EED)
        else:
            words.append(int(s))
    return np.random.SeedSequence(words)


def rng_for(seed: int, *stream: int | str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, *stream)))


def from_dict(raw: dict[str, Any], cls: type = Config, prefix: str = "") -> Any:
    """Build and validate ``cls`` (default :class:`Config`) from a nested dict."""
    if cls is Config:
        for key in (raw.get("experiments") or {}):
            if key in MOVED:
                raise ConfigError(f"experiments.{key}", f"moved to restoration.{MOVED[key]} "
                                  f"(one [restoration] section holds every threshold)")
        train = raw.get("train")
        for key in (train if isinstance(train, dict) else {}):
            if key in REMOVED:
                raise ConfigError(f"train.{key}", f"removed ({REMOVED[key]}); delete the key")
    return configschema.from_dict(raw, cls, prefix)


def load(path: str | Path | None) -> Config:
    """Load and validate a TOML config file; ``None`` gives the defaults."""
    if path is None:
        return Config()
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise XhapError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise XhapError(f"config file {path}: invalid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise XhapError(f"config file {path}: cannot read: {exc}") from None
    return from_dict(with_recipe(raw))
