"""What every figure of the report shares: colours per estimator and the log-axis floor.
Each experiment draws its own figures (``Result.figures``)."""

from __future__ import annotations

FLOOR = 1e-7   # effective PLR 0 is drawn at this floor on log axes
COLORS = {"baseline": "k", "xhap": "C3", "tcn": "C0", "convlstmtran": "C2", "zoh": "C7",
          "linear": "C8", "ridge": "C4"}


def color(name: str):
    """The colour of ``name`` (matplotlib's cycle for estimators without one)."""
    return COLORS.get(name, None)
