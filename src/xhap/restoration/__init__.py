"""Runtime restoration of lost haptic packets (paper Algorithm 2), plain and batched.

Two modes:

* ``paper``: a lost sample counts as restored when the estimate's mean absolute error over the
  3 axes is <= T_thr; the buffer then takes the estimate, otherwise zero (the paper's rule; it
  needs the true force, so it is an oracle evaluation);
* ``deployable``: the buffer always takes the estimate (what a real receiver can do); the same
  error criterion only scores it.
"""

from .algorithm import RestorationResult, restore_loop
from .engine import OneStepCache, StreamRestorer, restore_batched
from .stream import Stream

__all__ = ["restore_loop", "restore_batched", "RestorationResult", "StreamRestorer",
           "OneStepCache", "Stream"]
