"""Comparative phrases computed from the numbers they describe (never fixed text).

Every function returns a short phrase whose direction, factor and qualifier follow from its
arguments, so a report sentence built from them cannot contradict its numbers.
"""

from __future__ import annotations

import math


def factor(a: float, b: float, what: str, unit_fmt: str = "{:.2f}") -> str:
    """How ``a`` compares with ``b`` as a factor: '2.60x higher MSE than', '1.5x lower ...',
    or 'the same MSE as'."""
    if not (math.isfinite(a) and math.isfinite(b)) or a <= 0 or b <= 0:
        return f"a {what} not comparable with"
    if math.isclose(a, b, rel_tol=1e-3):
        return f"the same {what} as"
    if a > b:
        return f"{unit_fmt.format(a / b)}x higher {what} than"
    return f"{unit_fmt.format(b / a)}x lower {what} than"


def signed(x: float, unit: str = "", fmt: str = "{:.2f}") -> str:
    return f"{'+' if x >= 0 else '-'}{fmt.format(abs(x))}{unit}"


def versus(ours: float | None, theirs: float | None, unit: str = "", fmt: str = "{:.2f}") -> str:
    """'30.86 dB vs paper 30.82 dB (+0.04 dB)'."""
    if ours is None or theirs is None:
        return "n/a"
    return (f"{fmt.format(ours)}{unit} vs paper {fmt.format(theirs)}{unit} "
            f"({signed(ours - theirs, unit, fmt)})")


def within(diff: float, spread: float) -> bool:
    """Whether a difference is inside the seed spread (one combined standard deviation)."""
    return abs(diff) <= spread


def spread_phrase(diff: float, spread: float, unit: str = " dB") -> str:
    """'within the seed spread (std 0.48 dB)' or 'outside the seed spread (std 0.48 dB)'."""
    where = "within" if within(diff, spread) else "outside"
    return f"{where} the seed spread (std {spread:.2f}{unit})"


def combined(*stds: float) -> float:
    """The spread of a difference of independent estimates."""
    return math.sqrt(sum(s * s for s in stds))


def more_or_less(x: float, unit: str, what: str = "more", other: str = "less",
                 fmt: str = "{:.2f}") -> str:
    """'2.10 dB more' / '2.10 dB less' by the sign of ``x``."""
    return f"{fmt.format(abs(x))}{unit} {what if x >= 0 else other}"


def best(values: dict, lower_is_better: bool = True) -> str:
    """The key of the best value."""
    return (min if lower_is_better else max)(values, key=values.get)


def leaders(values: dict, lower_is_better: bool = True) -> list[str]:
    """Every key that ties for the best value (in the dict's order)."""
    if not values:
        return []
    b = (min if lower_is_better else max)(values.values())
    return [k for k, v in values.items() if v == b]


def names_phrase(names: list[str]) -> str:
    """'a', 'a and b', 'a, b and c'."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
