"""Matplotlib with the non-interactive Agg backend, and atomic PNG output."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


def save_figure(path: str | Path, draw: Callable, ncols: int = 1, nrows: int = 1,
                size: tuple[float, float] = (6.4, 4.2), title: str | None = None) -> Path:
    """Create a figure, call ``draw(ax)`` (or ``draw(axes)`` for a grid), save it atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import write_with

    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=True)
    try:
        draw(axes)
        if title:
            fig.suptitle(title)
        fig.tight_layout()
        write_with(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110), suffix=".png")
    finally:
        plt.close(fig)
    return Path(path)
