"""Small numerical helpers shared across the package."""

from __future__ import annotations

from collections.abc import Callable


def bisect_edge(ok: Callable[[float], bool], lo: float, hi: float, tol: float = 0.0,
                max_iter: int | None = None) -> tuple[float, float]:
    """Bracket the edge of a monotone predicate by bisection.

    ``ok`` must be False at ``lo`` and True at ``hi`` (the caller checks both ends) and change
    once in between. Halves the bracket while ``hi - lo > tol`` and at most ``max_iter``
    times; returns the final ``(lo, hi)``. For a predicate that holds *below* the edge pass
    ``lambda x: not ok(x)``.

    A step function of the argument (a Monte Carlo count with common random numbers) is fine
    here, where a root finder such as ``scipy.optimize.brentq`` wants a continuous sign change.
    """
    i = 0
    while hi - lo > tol and (max_iter is None or i < max_iter):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
        i += 1
    return lo, hi
