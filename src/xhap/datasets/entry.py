"""One session of a dataset as found on disk: where it is, its format, activity and repetition,
and the per-session options a manifest may set (trims, units, axis remapping)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import XhapError

UNITS = {"pos": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
         "vel": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
         "force": {"N": 1.0, "mN": 1e-3}}
DEFAULT_UNITS = {"pos": "m", "vel": "m/s", "force": "N"}
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Entry:
    path: Path                        # the session's file (a Kinaesthetic pair: its Client file)
    files: tuple[Path, ...]           # every file read for it (the cache key covers them)
    format: str                       # kinaesthetic | tum | xhap-npz | xhap-csv
    activity: str
    repetition: int
    trim_head_s: float = 0.0
    trim_tail_s: float = 0.0
    units: dict = field(default_factory=lambda: dict(DEFAULT_UNITS))
    axes: tuple[str, ...] = AXES      # output axis i = sign * input axis, e.g. ("x", "-z", "y")

    def options(self) -> dict:
        """What changes the prepared arrays besides the files (part of the cache key)."""
        return {"format": self.format, "units": dict(sorted(self.units.items())),
                "axes": list(self.axes)}


def check_units(units: dict, where: str) -> dict:
    out = dict(DEFAULT_UNITS)
    for k, v in units.items():
        if k not in UNITS:
            raise XhapError(f"{where}: units: unknown quantity {k!r} (known: pos, vel, force)")
        if v not in UNITS[k]:
            raise XhapError(f"{where}: units.{k}: unknown unit {v!r} "
                            f"(known: {', '.join(UNITS[k])})")
        out[k] = v
    return out


def check_axes(axes, where: str) -> tuple[str, ...]:
    axes = tuple(str(a).strip() for a in axes)
    if len(axes) != 3 or sorted(a.lstrip("+-") for a in axes) != list(AXES):
        raise XhapError(f"{where}: axes must name x, y and z once each with an optional sign, "
                        f"e.g. [\"x\", \"-z\", \"y\"], got {list(axes)}")
    return axes


def remap(a: np.ndarray, axes: tuple[str, ...]) -> np.ndarray:
    """[n, 3] -> [n, 3]: output axis i is the input axis ``axes[i]`` with its sign."""
    if axes == AXES:
        return a
    cols = []
    for spec in axes:
        sign = -1.0 if spec.startswith("-") else 1.0
        cols.append(sign * a[:, AXES.index(spec.lstrip("+-"))])
    return np.column_stack(cols)
