"""Training: the paper's composite loss, scheduled teacher forcing, checkpoints and resume."""

from .fit import fit
from .loss import composite_loss, teacher_forcing_prob
from .train import TrainResult, train
from .workflow import train_into, trainable

__all__ = ["composite_loss", "teacher_forcing_prob", "train", "TrainResult", "fit",
           "train_into", "trainable"]
