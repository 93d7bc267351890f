"""What every figure of the report shares: colours per estimator and the log-axis floor.
Each experiment draws its own figures (``Result.figures``)."""

from __future__ import annotations

FLOOR = 1e-7   # effective PLR 0 is drawn at this floor on log axes
COLORS = {"baseline": "k", "xhap": "C3", "tcn": "C0", "convlstmtran": "C2", "zoh": "C7",
          "linear": "C8", "ridge": "C4", "kalman": "C5"}
SPARE = ("C1", "C6", "C9", "tab:olive", "tab:cyan", "navy", "maroon", "teal")


def color(name: str) -> str:
    """The colour of ``name``; an estimator without one gets a spare colour picked by a
    stable hash of its name (never None: a bar chart needs a colour for every bar)."""
    import zlib

    return COLORS.get(name) or SPARE[zlib.crc32(name.encode()) % len(SPARE)]
