"""Training: the paper's composite loss, scheduled teacher forcing, checkpoints and resume."""

from .loss import composite_loss, teacher_forcing_prob
from .train import TrainResult, fit, fit_ridge, train
from .workflow import train_into, trainable

__all__ = ["composite_loss", "teacher_forcing_prob", "train", "TrainResult", "fit", "fit_ridge",
           "train_into", "trainable"]
