"""Real-time use at the operator side: a streaming restorer for a 1 kHz loop."""

from .restorer import Restorer

__all__ = ["Restorer"]
