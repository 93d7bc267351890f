"""Physical bounds on a loaded recording: what a haptic session can hold.

A finite but absurd value (1e308 N in one force sample, a position a kilometre away) passes
every parse and then poisons what is fitted on it (every weight NaN) without an error. Each
loader checks its arrays against these bounds before anything else reads them, and names the
file, the line (text) or row (NPZ) and the column of the first value outside them.

The defaults are wide margins over the devices this project models, so that no real session
is refused (docs/data.md, "Physical bounds"): force 100 N (the Phantom Omni peaks at 3.3 N and
the Novint Falcon at 9 N, CHAI3D's device files; 100 N leaves room for a robot's force/torque
sensor in a hard contact), position 2 m from the origin (the devices' workspaces are 0.16 m
wide or less; 2 m covers an arm's reach and a tracker's origin offset), velocity 20 m/s (human
reaching peaks near 1-3 m/s), duration 24 h. They are configurable (``[data] max_force_n``,
``max_position_m``, ``max_velocity_mps``, ``max_duration_s``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .tables import TraceFileError

# quantity -> (the Bounds field, the SI unit, the config key)
_LIMITS = {"pos": ("position_m", "m", "data.max_position_m"),
           "vel": ("velocity_mps", "m/s", "data.max_velocity_mps"),
           "force": ("force_n", "N", "data.max_force_n")}


@dataclass(frozen=True)
class Bounds:
    """Largest magnitude per quantity, in the units of the arrays checked (SI by default)."""

    force_n: float = 100.0
    position_m: float = 2.0
    velocity_mps: float = 20.0
    duration_s: float = 86_400.0
    stored_units: bool = False        # bounds converted to the file's own units (in_units)

    @classmethod
    def of(cls, data) -> Bounds:
        """The bounds of a :class:`~xhap.config.DataConfig` (its ``max_*`` settings)."""
        return cls(data.max_force_n, data.max_position_m, data.max_velocity_mps,
                   data.max_duration_s)

    def in_units(self, scale: dict[str, float]) -> Bounds:
        """The same bounds for arrays stored in other units: ``scale[q]`` converts a stored
        value of quantity q ("pos", "vel", "force") to SI."""
        scale = {q: s for q, s in scale.items() if q in _LIMITS and s != 1.0}
        if not scale:
            return self
        return replace(self, stored_units=True,
                       **{_LIMITS[q][0]: getattr(self, _LIMITS[q][0]) / s
                          for q, s in scale.items()})

    def check(self, path: str | Path, quantity: str, a: np.ndarray, rows=None,
              columns=None) -> None:
        """Refuse ``a`` [n, k] when a value is not finite or beyond the bound of ``quantity``.

        ``rows``: the 1-based file line of each row (text) or None (NPZ: the 0-based row);
        ``columns``: a name per column (default x, y, z)."""
        field, si, key = _LIMITS[quantity]
        lim = float(getattr(self, field))
        bad = ~(np.abs(a) <= lim)                  # NaN compares false: caught here too
        if not bad.any():
            return
        r, c = (int(v) for v in np.argwhere(bad)[0])
        where = f"{path}:{rows[r]}" if rows is not None else f"{path}: row {r}"
        col = columns[c] if columns is not None else f"{quantity}_{'xyz'[c]}"
        v = float(a[r, c])
        what = f"non-finite value {v}" if not np.isfinite(v) else \
            f"{v:.6g} is beyond the physical bound of {lim:g} " + \
            ("in the file's units" if self.stored_units else si)
        raise TraceFileError(f"{where}: column {col}: {what} ({key} sets it)")

    def check_duration(self, path: str | Path, t: np.ndarray) -> None:
        """Refuse a session longer than ``duration_s`` (e.g. one absurd last timestamp)."""
        span = float(t[-1] - t[0]) if t.size else 0.0
        if not span <= self.duration_s:
            raise TraceFileError(f"{path}: the timestamps span {span:.6g} s, beyond the "
                                 f"{self.duration_s:g} s a session may last "
                                 f"(data.max_duration_s sets it)")

    def check_trace(self, path, t, pos, vel, force, rows=None, columns=None) -> None:
        """Every array of a session: time span, then position, velocity and force."""
        self.check_duration(path, t)
        for q, a, cols in (("pos", pos, columns and columns[0:3]),
                           ("vel", vel, columns and columns[3:6]),
                           ("force", force, columns and columns[6:9])):
            self.check(path, q, a, rows, cols)


DEFAULT = Bounds()
