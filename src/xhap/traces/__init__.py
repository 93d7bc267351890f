"""Haptic traces: the teleoperation simulator, trace files, and loaders for real recordings.

A :class:`Trace` holds one session at 1 kHz: time (s), operator position (m) and velocity (m/s),
teleoperator force (N), and metadata.
"""

from .schema import ACTIVITIES, ACTIVITY_LABELS, Trace

__all__ = ["Trace", "ACTIVITIES", "ACTIVITY_LABELS"]
