"""The teleoperation loop closed over the lossy link (docs/loop.md).

* :mod:`.channel`: what sits between the two sides of a world's loop, per tick (a perfect link,
  or a delayed lossy link each way with a receiver on the force stream);
* :mod:`.run`: one session in the loop, and the same session over a perfect link;
* :mod:`.metrics`: energy, transparency, JND, contact and oscillation figures beside the
  lossless loop.
"""

from .channel import LinkChannel, PerfectChannel
from .metrics import compare
from .run import LoopRun, run_loop

__all__ = ["LinkChannel", "PerfectChannel", "LoopRun", "run_loop", "compare"]
