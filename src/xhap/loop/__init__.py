"""The teleoperation loop closed over the lossy link (docs/loop.md).

* :mod:`.channel`: what sits between the two sides of a world's loop, per tick (a perfect link,
  or a delayed lossy link each way with a receiver on the force stream);
* :mod:`.backward`: the force stream (a packet per tick with a receiver, or deadband-coded
  with the acknowledgment);
* :mod:`.control`: the registered passivity controllers and command policies;
* :mod:`.run`: one session in the loop, and the same session over a perfect link;
* :mod:`.metrics`: energy, transparency, JND, contact and oscillation figures beside the
  lossless loop.
"""

from .backward import DeadbandBackward, PredictiveBackward, RawBackward
from .channel import LinkChannel, PerfectChannel
from .control import COMMANDS, PASSIVITY
from .metrics import compare, task
from .run import LoopRun, load_receiver, run_loop

__all__ = ["LinkChannel", "PerfectChannel", "LoopRun", "run_loop", "load_receiver", "compare",
           "task",
           "PASSIVITY", "COMMANDS", "RawBackward", "DeadbandBackward",
           "PredictiveBackward"]
