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
from .configschema import bounds as _range
from .configschema import choice as _choice
from .configschema import merge as _merge
from .configschema import to_dict, to_toml, undot
from .errors import ConfigError, XhapError
from .recipes import BASES, INITS, OUTPUTS, PRETRAINED_BELOW_MIN, QUICK, RECIPES  # noqa: F401

MCS_BITS = {"bpsk": 1, "qpsk": 2, "16qam": 4}


@dataclass(frozen=True)
class FecConfig:
    """The FEC model: ``heuristic`` (the paper's shape, ``G = gain_db * (1 - R) * ramp(SNR)``
    on top of uncoded BER -> PER) or ``nr-ldpc`` (5G NR LDPC BLER from the shipped Sionna
    table, xhap.link.nr_ldpc); see docs/link-model.md."""

    model: str = field(default="heuristic", metadata=_choice("heuristic", "nr-ldpc"))
    gain_db: float = field(default=6.93, metadata=_range(0.0, 60.0))
    snr_lo_db: float = field(default=-5.0, metadata=_range(-50.0, 50.0))
    snr_hi_db: float = field(default=5.0, metadata=_range(-50.0, 80.0))

    def validate(self, prefix: str) -> None:
        if self.snr_hi_db <= self.snr_lo_db:
            raise ConfigError(f"{prefix}.snr_hi_db", "must be greater than snr_lo_db")


@dataclass(frozen=True)
class LinkConfig:
    """Link-level model of paper Sec. III (Table III defaults)."""

    snr_process: str = field(default="ar1", metadata=_choice("ar1", "literal"))
    rho: float = field(default=0.95, metadata=_range(0.0, 1.0, hi_open=True))
    sigma_sh_db: float = field(default=4.0, metadata=_range(0.0, 30.0))
    fading: str = field(default="rayleigh", metadata=_choice("rayleigh", "none"))
    l_div: int = field(default=3, metadata=_range(1, 64))
    mcs: str = field(default="qpsk", metadata=_choice(*MCS_BITS))
    code_rate: float = field(default=0.602, metadata=_range(0.0, 1.0, lo_open=True))
    packet_bits: int = field(default=256, metadata=_range(1, 1_000_000))
    snr_definition: str = field(default="es_n0", metadata=_choice("es_n0", "eb_n0"))
    fec: FecConfig = field(default_factory=FecConfig)
    # a long run is made of segments of this many steps, each from its own seed and a
    # stationary start (~9.3 h of packets at 1 kHz): the unit split across workers
    segment_steps: int = field(default=1 << 25, metadata=_range(1000, 10**12))

    @property
    def bits_per_symbol(self) -> int:
        return MCS_BITS[self.mcs]

    @property
    def spectral_efficiency(self) -> float:
        """eta = b(M) * R in bit/s/Hz (paper Eq. 7)."""
        return self.bits_per_symbol * self.code_rate


@dataclass(frozen=True)
class SearchConfig:
    """Minimum-SNR search (bisection over mean SNR with common random numbers)."""

    target_plr: float = field(default=1e-5, metadata=_range(0.0, 1.0, True, True))
    steps: int = field(default=1_000_000, metadata=_range(1, 10**10))
    seeds: int = field(default=5, metadata=_range(1, 1000))
    lo_db: float = field(default=-10.0, metadata=_range(-100.0, 100.0))
    hi_db: float = field(default=60.0, metadata=_range(-100.0, 150.0))
    tol_db: float = field(default=0.01, metadata=_range(1e-6, 10.0))

    def validate(self, prefix: str) -> None:
        if self.hi_db <= self.lo_db:
            raise ConfigError(f"{prefix}.hi_db", "must be greater than lo_db")


@dataclass(frozen=True)
class CoverageConfig:
    """3GPP TR 38.901 UMa link budget and coverage (paper Sec. VI-A, Table III)."""

    fc_ghz: float = field(default=1.8, metadata=_range(0.5, 100.0))
    bandwidth_hz: float = field(default=20e6, metadata=_range(1e3, 1e10))
    ptx_dbm: float = field(default=43.0, metadata=_range(-50.0, 80.0))
    gtx_dbi: float = field(default=8.0, metadata=_range(-30.0, 50.0))
    grx_dbi: float = field(default=0.0, metadata=_range(-30.0, 50.0))
    noise_figure_db: float = field(default=7.0, metadata=_range(0.0, 30.0))
    noise_floor: str = field(default="paper", metadata=_choice("paper", "ktb"))
    noise_floor_dbm: float = field(default=-90.0, metadata=_range(-200.0, 0.0))
    h_bs_m: float = field(default=25.0, metadata=_range(10.0, 150.0))
    h_ut_m: float = field(default=1.5, metadata=_range(1.0, 22.5))
    nlos_model: str = field(default="standard", metadata=_choice("standard", "optional"))
    sigma_los_db: float = field(default=4.0, metadata=_range(0.0, 30.0))
    sigma_nlos_db: float = field(default=6.0, metadata=_range(0.0, 30.0))
    target: float = field(default=0.99, metadata=_range(0.0, 1.0, True, True))
    d_min_m: float = field(default=10.0, metadata=_range(1.0, 5000.0))
    d_max_m: float = field(default=5000.0, metadata=_range(10.0, 1e5))

    def validate(self, prefix: str) -> None:
        if self.d_max_m <= self.d_min_m:
            raise ConfigError(f"{prefix}.d_max_m", "must be greater than d_min_m")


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
    # empty: report on the selection repetitions (the pre-issue-13 two-way split, flagged)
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
    # where training starts (INITS): "auto" is "pretrained" when the training split is under
    # PRETRAINED_BELOW_MIN minutes of recordings and shipped pretrained weights fit, else scratch
    # (none ship today: docs/estimators.md, "Pretrained start")
    init: str = field(default="auto", metadata=_choice(*INITS))
    # weight of rollout step h in the loss, decay^(h-1) (normalised): the probability that a
    # burst lasts h samples when bursts end with probability 1 - decay each step; 1: equal
    horizon_decay: float = field(default=0.7, metadata=_range(0.0, 1.0, lo_open=True))
    grad_clip: float = field(default=1.0, metadata=_range(0.0, 1e6))
    threads: int = field(default=0, metadata=_range(0, 1024))
    ridge_alpha: float = field(default=1.0, metadata=_range(0.0, 1e12))
    # wall-time cap per model (minutes; 0: none): whichever of the epochs and this ends first
    budget_min: float = field(default=0.0, metadata=_range(0.0, 1e6))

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
class ExperimentsConfig:
    """The paper's experiments (Sec. VI); ``xhap reproduce --quick`` shrinks them."""

    # estimator names (xhap models); empty: every registered estimator, in registry order
    estimators: tuple[str, ...] = ()
    steps: int = field(default=1_000_000, metadata=_range(1000, 10**10))
    seeds: int = field(default=3, metadata=_range(1, 1000))
    thresholds: tuple[float, ...] = field(default=(0.05, 0.1, 0.2, 0.3),
                                          metadata=_range(0.0, 100.0))
    sweep_steps: int = field(default=200_000, metadata=_range(1000, 10**10))
    tol_db: float = field(default=0.1, metadata=_range(1e-4, 5.0))
    min_snr_mcs: tuple[str, ...] = ("qpsk:0.602", "16qam:0.658")
    deployable: bool = True
    deployable_thresholds: tuple[float, ...] = field(default=(0.1,),
                                                     metadata=_range(0.0, 100.0))
    coverage_threshold: float = field(default=0.1, metadata=_range(0.0, 100.0))
    # the T_thr (N) that the report's headline tables and sentences quote (paper: 0.1 N)
    headline_threshold: float = field(default=0.1, metadata=_range(0.0, 100.0))
    mcs_list: tuple[str, ...] = ("qpsk:0.602", "16qam:0.378", "16qam:0.658")
    mcs_snrs_db: tuple[float, ...] = (20.0, 30.0)
    mcs_thresholds: tuple[float, ...] = field(
        default=(0.05, 0.1, 0.2, 0.3, 0.5, 0.8),
        metadata=_range(0.0, 100.0))
    burst_lengths: tuple[int, ...] = field(default=(1, 2, 3, 4, 5, 6, 7, 8, 9, 10),
                                           metadata=_range(1, 10_000))
    burst_snrs_db: tuple[float, ...] = (20.0, 30.0)
    burst_thresholds: tuple[float, ...] = field(default=(0.1, 0.2), metadata=_range(0.0, 100.0))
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
    capacity_threshold: float = field(default=0.1, metadata=_range(0.0, 100.0))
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
    the seeds of a search: ``workers`` local processes (1: in this process; 0: one per core)
    or a Dask scheduler (``tcp://HOST:PORT``; needs the ``cluster`` extra). Any choice gives
    the same numbers. ``xhap reproduce`` uses ``experiments.workers`` and ``--scheduler``."""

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


def parse_mcs(item: str, key: str = "mcs") -> tuple[str, float]:
    """'qpsk:0.602' -> ('qpsk', 0.602), validated."""
    try:
        mcs, rate = item.split(":")
        r = float(rate)
    except ValueError:
        raise ConfigError(key, f"expected 'MCS:RATE' such as 'qpsk:0.602', got {item!r}") from None
    if mcs not in MCS_BITS:
        raise ConfigError(key, f"unknown MCS {mcs!r} in {item!r}")
    if not 0.0 < r <= 1.0:
        raise ConfigError(key, f"code rate must be in (0, 1], got {r!r}")
    return mcs, r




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
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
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
