"""Write a trace in the foreign formats the loaders read: a Kinaesthetic Client/Server pair
(with its own clock offset and robot delay) and a TUM MP/MV/SF file. For tests, benchmarks and
users who want to feed simulated sessions to tools that read those formats."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io import write_text
from .schema import Trace

KIN_HEADER = ["Timestamp", "PositionX", "PositionY", "PositionZ", "VelocityX", "VelocityY",
              "VelocityZ", "ForceX", "ForceY", "ForceZ", "PacketRate"]
TUM_HEADER = ["MP_x", "MP_y", "MP_z", "MV_x", "MV_y", "MV_z", "SF_x", "SF_y", "SF_z"]


def _table(header, data, fmt) -> str:
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt=fmt)
    return buf.getvalue()


def write_kinaesthetic(trace: Trace, folder: str | Path, name: str, clock_offset_s: float = 0.0,
                       delay_samples: int = 0, t0_us: float = 1.7e15) -> tuple[Path, Path]:
    """``folder/NAMEClient.csv`` (operator position and velocity, timestamps in microseconds
    on the client clock) and ``folder/NAMEServer.csv`` (the force, and the robot's position
    ``delay_samples`` late, on a server clock ``clock_offset_s`` ahead)."""
    folder = Path(folder)
    n = len(trace)
    t_us = t0_us + (trace.t - trace.t[0]) * 1e6
    rate = np.full((n, 1), 1000.0)
    pos_s = trace.pos if delay_samples <= 0 else np.vstack(
        [np.repeat(trace.pos[:1], delay_samples, 0), trace.pos[:-delay_samples]])
    fmt = ["%.0f"] + ["%.9g"] * 9 + ["%.0f"]
    client = np.column_stack([t_us, trace.pos, trace.vel, np.zeros((n, 3)), rate])
    server = np.column_stack([t_us + clock_offset_s * 1e6, pos_s, trace.vel, trace.force, rate])
    c = write_text(folder / f"{name}Client.csv", _table(KIN_HEADER, client, fmt))
    s = write_text(folder / f"{name}Server.csv", _table(KIN_HEADER, server, fmt))
    return c, s


def write_tum(trace: Trace, path: str | Path, with_time: bool = False) -> Path:
    """A TUM-style CSV: MP (operator position), MV (velocity), SF (force), optionally a time
    column in seconds first."""
    header, cols, fmt = list(TUM_HEADER), [trace.pos, trace.vel, trace.force], ["%.9g"] * 9
    if with_time:
        header, cols, fmt = ["time_s", *header], [trace.t[:, None], *cols], ["%.6f", *fmt]
    return write_text(path, _table(header, np.column_stack(cols), fmt))
