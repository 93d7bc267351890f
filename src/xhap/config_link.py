"""The link sections of the configuration: ``[link]`` (with ``[link.fec]`` and ``[link.loss]``),
``[search]`` and ``[coverage]`` (paper Sec. III and VI-A, Table III defaults), the link's
receiving end, ``[teleop]`` (the operator's packet clock), what crosses it, ``[codec]`` (the
perceptually coded stream), and the loop closed over it, ``[loop]``.

Component names (``link.snr_process``, ``link.fec.model``, ``link.loss.model``) are checked
against their registries (:mod:`xhap.link`) where a config enters a command, so a
component registered in one file (or by a plugin package) is configurable without a line here;
a loss model's own parameters are its table ``[link.loss.NAME]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from .activities import ACTIVITIES
from .configschema import bounds as _range
from .configschema import choice as _choice
from .errors import ConfigError

MCS_BITS = {"bpsk": 1, "qpsk": 2, "16qam": 4}


@dataclass(frozen=True)
class FecConfig:
    """The FEC model: ``heuristic`` (the paper's shape, ``G = gain_db * (1 - R) * ramp(SNR)``
    on top of uncoded BER -> PER) or ``nr-ldpc`` (5G NR LDPC BLER from the shipped Sionna
    table, xhap.link.nr_ldpc); see docs/link-model.md."""

    model: str = "heuristic"        # a registered Fec (xhap.link.fec.FECS)
    gain_db: float = field(default=6.93, metadata=_range(0.0, 60.0))
    snr_lo_db: float = field(default=-5.0, metadata=_range(-50.0, 50.0))
    snr_hi_db: float = field(default=5.0, metadata=_range(-50.0, 80.0))

    def validate(self, prefix: str) -> None:
        if self.snr_hi_db <= self.snr_lo_db:
            raise ConfigError(f"{prefix}.snr_hi_db", "must be greater than snr_lo_db")


@dataclass(frozen=True)
class LossConfig:
    """Which packets are lost (:mod:`xhap.link.loss`): ``snr`` (default), the SNR-driven link
    above (paper Sec. III: SNR process -> FEC -> PER -> Bernoulli); ``gilbert-elliott``, a
    two-state Markov channel (good -> bad with ``p_gb`` per packet, bad -> good with ``p_bg``;
    a packet is lost with ``loss_good`` / ``loss_bad`` in each), not driven by the SNR;
    ``trace``, a recorded loss log (``trace``: a text file with one 0/1 per packet, 1 = lost),
    read from a seeded circular offset. The experiments that search or sweep the mean SNR need
    an SNR-driven model; docs/link-model.md."""

    COMPONENT_TABLES: ClassVar[str] = "components"

    model: str = "snr"              # a registered LossModel (xhap.link.loss.LOSS_MODELS)
    p_gb: float = field(default=0.002, metadata=_range(0.0, 1.0))
    p_bg: float = field(default=0.3, metadata=_range(0.0, 1.0, lo_open=True))
    loss_good: float = field(default=0.0, metadata=_range(0.0, 1.0))
    loss_bad: float = field(default=0.5, metadata=_range(0.0, 1.0))
    trace: str = ""
    # [link.loss.NAME]: the constructor keywords of the loss model NAME (a plugin's own
    # parameters; checked against its constructor where it is built): ((NAME, ((key, value),
    # ...)), ...), hashable like the rest of the config
    components: tuple = ()

    def table(self, name: str) -> dict:
        """The parameters ``[link.loss.NAME]`` sets ({} if none)."""
        return dict(next((t for k, t in self.components if k == name), ()))


@dataclass(frozen=True)
class LinkConfig:
    """Link-level model of paper Sec. III (Table III defaults)."""

    snr_process: str = "ar1"        # a registered SnrProcess (xhap.link.snr_process)
    rho: float = field(default=0.95, metadata=_range(0.0, 1.0, hi_open=True))
    sigma_sh_db: float = field(default=4.0, metadata=_range(0.0, 30.0))
    fading: str = field(default="rayleigh", metadata=_choice("rayleigh", "none"))
    l_div: int = field(default=3, metadata=_range(1, 64))
    mcs: str = field(default="qpsk", metadata=_choice(*MCS_BITS))
    code_rate: float = field(default=0.602, metadata=_range(0.0, 1.0, lo_open=True))
    packet_bits: int = field(default=256, metadata=_range(1, 1_000_000))
    snr_definition: str = field(default="es_n0", metadata=_choice("es_n0", "eb_n0"))
    fec: FecConfig = field(default_factory=FecConfig)
    loss: LossConfig = field(default_factory=LossConfig)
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
class TeleopConfig:
    """The operator side of ``xhap teleop`` (:mod:`xhap.realtime.receive`): how its clock is
    fixed from the packets and when a packet's timing is not believed. A force beyond
    ``data.max_force_n`` on an axis is malformed, like one that is not finite."""

    # consecutive paced packets of one source whose offsets agree: the clock and the peer
    sync_packets: int = field(default=4, metadata=_range(2, 1000))
    # a packet more than this earlier than its tick's time is inconsistent (never used)
    clock_tolerance_ms: float = field(default=20.0, metadata=_range(0.0, 1e4, lo_open=True))
    # the clock follows the stream only after it has disagreed this long
    resync_ms: float = field(default=100.0, metadata=_range(0.0, 1e6))
    # HOST:PORT of the only source heard; empty: the source the clock synchronised on
    peer: str = ""


@dataclass(frozen=True)
class LoopConfig:
    """The teleoperation loop closed over the link (``xhap loop run``, the ``closed-loop``
    experiment; docs/loop.md). ``passivity`` and ``command`` name registered components
    (:mod:`xhap.loop.control`), checked where a config enters a command."""

    # one-way delay of each direction (ms); 0: the world's (drawn per session)
    delay_ms: float = field(default=0.0, metadata=_range(0.0, 1000.0))
    passivity: str = "none"           # a registered passivity controller: none, tdpa
    command: str = "hold"             # what the far side does on a lost command: hold, extrapolate
    horizon_ms: float = field(default=20.0, metadata=_range(0.0, 1e4))   # extrapolate's longest
    # the backward stream: a packet per tick, or deadband- or predictive-coded (codec.k,
    # codec.a_n, codec.heartbeat_ms; predictive with codec.predictor)
    codec: str = field(default="none", metadata=_choice("none", "deadband", "predictive"))
    ack: bool = False                 # commands acknowledge the coded stream (resend on a loss)
    # the closed-loop experiment: sessions of duration_s, loop.seeds root seeds (seed + s: the
    # session and the draws), the activities (empty: all five), operating points at the lowest
    # open-loop minimum SNR of the receivers minus snr_below_db (and the hold's own minimum),
    # at the middle of delays_ms; the delays at the middle operating point; each under every
    # controller of passivities
    duration_s: float = field(default=10.0, metadata=_range(2.0, 3600.0))
    seeds: int = field(default=2, metadata=_range(1, 100))
    activities: tuple[str, ...] = ()
    snr_below_db: tuple[float, ...] = field(default=(0.0, 3.0, 6.0),
                                            metadata=_range(-30.0, 60.0))
    delays_ms: tuple[float, ...] = field(default=(1.0, 5.0, 20.0), metadata=_range(1.0, 1000.0))
    passivities: tuple[str, ...] = ("none", "tdpa")

    def validate(self, prefix: str) -> None:
        bad = [a for a in self.activities if a not in ACTIVITIES]
        if bad:
            raise ConfigError(f"{prefix}.activities", f"unknown activity {bad[0]!r} (known: "
                                                      f"{', '.join(ACTIVITIES)})")
        for key in ("snr_below_db", "delays_ms", "passivities"):
            if not getattr(self, key):
                raise ConfigError(f"{prefix}.{key}", "must not be empty")


@dataclass(frozen=True)
class CodecConfig:
    """Perceptual coding of the force stream (:mod:`xhap.codec`; docs/codec.md): ``none`` (one
    packet per sample, the paper's), ``deadband`` (send when the force leaves ``k |F_sent| +
    a``) or ``predictive`` (sender and receiver run ``predictor``; send when its estimate
    leaves the deadband). A keep-alive every ``heartbeat_ms``; the receiver restores with
    ``restorer`` once it knows of a loss ("": the hold for deadband, the predictor for
    predictive). Perceptual error: ``|F^ - F| > k_jnd |F| + a_n``. The ``codec`` experiment
    sweeps ``k_grid`` over the first ``samples`` of each reported session (0: all)."""

    model: str = field(default="none", metadata=_choice("none", "deadband", "predictive"))
    k: float = field(default=0.1, metadata=_range(0.0, 10.0))
    a_n: float = field(default=0.02, metadata=_range(0.0, 100.0))
    k_vel: float = field(default=0.0, metadata=_range(0.0, 100.0))
    heartbeat_ms: int = field(default=20, metadata=_range(1, 10_000))
    predictor: str = "ridge"
    restorer: str = ""
    k_jnd: float = field(default=0.1, metadata=_range(0.0, 10.0))
    k_grid: tuple[float, ...] = field(default=(0.025, 0.05, 0.1, 0.15, 0.2),
                                      metadata=_range(0.0, 10.0))
    # predictors of the codec experiment's predictive rows (empty: experiments.estimators)
    predictors: tuple[str, ...] = ()
    samples: int = field(default=5_000, metadata=_range(0, 10**9))
    snr_db: float = field(default=20.0, metadata=_range(-50.0, 100.0))
    # the codec experiment's minimum SNR: loss-induced outage share (outside the JND under
    # loss, inside without) at most this, bisected to search_tol_db
    outage_target: float = field(default=1e-3, metadata=_range(0.0, 1.0, lo_open=True))
    search_tol_db: float = field(default=0.1, metadata=_range(1e-3, 5.0))
    # capacity with coded traffic: users dropped per cell (more than experiments.capacity_users:
    # coded users cost a fraction of a slot), and the share of packets that may miss their slot
    capacity_users: int = field(default=1500, metadata=_range(1, 10**6))
    delay_target: float = field(default=1e-3, metadata=_range(0.0, 1.0))
