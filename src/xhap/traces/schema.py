"""The in-memory trace and its invariants."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..activities import ACTIVITIES, ACTIVITY_LABELS  # noqa: F401  (re-exported)

# contact flags stored by the simulator (real recordings have none)
FREE, SURFACE, OBJECT = 0, 1, 2


@dataclass
class Trace:
    """One teleoperation session sampled on a uniform grid.

    Attributes:
        t: [n] seconds, strictly increasing.
        pos: [n, 3] operator (human-side device) position, m.
        vel: [n, 3] operator velocity as the device reports it, m/s.
        force: [n, 3] force measured at the teleoperator, N.
        meta: activity, repetition, seed, source, every simulator parameter, ...
        contact: optional [n] int8 (0 free, 1 rigid surface, 2 movable object).
    """

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    contact: np.ndarray | None = None

    def __post_init__(self):
        n = self.t.shape[0]
        for name in ("pos", "vel", "force"):
            a = getattr(self, name)
            if a.shape != (n, 3):
                raise ValueError(f"{name} must have shape ({n}, 3), got {a.shape}")
        if self.contact is not None and self.contact.shape != (n,):
            raise ValueError("contact must have shape (n,)")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def operator(self) -> np.ndarray:
        """[n, 6] operator state: position then velocity (the model's X_op channels)."""
        return np.concatenate([self.pos, self.vel], axis=1)

    @property
    def rate_hz(self) -> float:
        if len(self) < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    @property
    def activity(self) -> str:
        return str(self.meta.get("activity", "unknown"))

    def slice(self, start: int, stop: int | None = None) -> Trace:
        sl = slice(start, stop)
        return Trace(self.t[sl], self.pos[sl], self.vel[sl], self.force[sl], dict(self.meta),
                     None if self.contact is None else self.contact[sl])

    def trimmed(self, head: int, tail: int) -> Trace:
        """Drop ``head`` samples at the start and ``tail`` at the end (activation transients)."""
        if head + tail >= len(self):
            raise ValueError(f"cannot trim {head}+{tail} samples from a trace of {len(self)}")
        return self.slice(head, len(self) - tail if tail else None)
