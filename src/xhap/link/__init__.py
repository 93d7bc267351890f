"""Wireless link model of paper Sec. III: SNR process -> FEC gain -> BER -> PER -> losses.

Public API::

    from xhap.link import simulate_plr, min_snr, ber, per, fec_gain_db, analytic_plr
"""

# the built-in components register themselves on import (a new one: its file + a line here)
from . import fec, loss, nr_ldpc, snr_process  # noqa: F401
from .ber import analytic_plr, ber, per, per_from_snr_db
from .channel import ChannelDraws, draw_channel
from .fec import fec_gain_db
from .gilbert_elliott import gilbert_elliott
from .loss import LOSS_MODELS, LossModel, loss_model
from .search import SearchResult, min_snr, min_snr_single
from .simulate import LinkResult, simulate_plr

__all__ = [
    "ChannelDraws", "draw_channel", "ber", "per", "per_from_snr_db", "analytic_plr",
    "fec_gain_db", "simulate_plr", "LinkResult", "min_snr", "min_snr_single", "SearchResult",
    "gilbert_elliott", "LossModel", "LOSS_MODELS", "loss_model", "check_components",
]


def check_components(link) -> None:
    """Every component the link config names is registered (one ConfigError line naming the
    key): the SNR process, the FEC model and the loss model."""
    snr_process.SNR_PROCESSES.get(link.snr_process)
    fec.FECS.get(link.fec.model)
    LOSS_MODELS.get(link.loss.model)
