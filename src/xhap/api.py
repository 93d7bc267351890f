"""What a component from another package subclasses: the public base classes.

    import numpy as np
    from xhap.api import LossModel, Receiver

    class Half(Receiver):                       # no parameters to fit
        def predict(self, force, operator):     # float32 [N, L, 3], [N, L, 6] -> [N, 3]
            return 0.5 * force[:, -1, :]

    class EveryTenth(LossModel):
        snr_driven = False
        def __init__(self, offset: int = 0):
            self.offset = offset
        def lost_steps(self, steps, seed, stream, snr_db=None):
            return np.arange(self.offset, steps, 10, dtype=np.int64)

and, in the package's metadata, one entry point each (:mod:`xhap.plugins`)::

    [project.entry-points."xhap.receivers"]
    half = "my_package:Half"
    [project.entry-points."xhap.loss_models"]
    every-tenth = "my_package:EveryTenth"

``xhap models`` then lists ``half``, ``xhap evaluate --models half`` scores it, and
``[link.loss] model = "every-tenth"`` with ``[link.loss.every-tenth] offset = 3`` runs the loss
model with its own parameters. The built-in components subclass the same classes.
"""

from .estimators.receiver import FittedReceiver, FixedReceiver, Receiver
from .estimators.spec import FittedSpec, FixedSpec, Spec
from .experiments.base import Experiment, ReportContext, Table
from .link.fec import Fec
from .link.loss import LossModel

__all__ = ["Receiver", "FixedReceiver", "FittedReceiver", "Spec", "FixedSpec", "FittedSpec",
           "LossModel", "Fec", "Experiment", "ReportContext", "Table"]
