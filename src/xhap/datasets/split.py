"""Splits of a dataset: by repetition where an activity has several sessions, by time where it
has one (never a window across the cut: a gap of at least one window separates the parts)."""

from __future__ import annotations

from ..errors import XhapError
from ..traces.schema import Trace
from ..windows import Split


def held_out(reps: list[int], val_repetitions) -> set[int]:
    """The repetitions of one activity that are held out: those in ``val_repetitions``, or,
    where it has none of them, its last one."""
    chosen = {r for r in reps if r in set(val_repetitions)}
    return chosen or {max(reps)}


def split_sessions(sessions: list[tuple[Trace, str, int, str]], val_repetitions,
                   window: int, fraction: float = 0.25) -> Split:
    """``sessions``: (trimmed trace, activity, repetition, name) in dataset order.

    An activity with several sessions holds out repetitions (:func:`held_out`); one with a
    single session gives its last ``fraction`` to validation and the part before it, up to a
    gap of ``window`` samples, to training. Raises when an activity leaves nothing to train on
    or to validate with."""
    by_act: dict[str, list] = {}
    for s in sessions:
        by_act.setdefault(s[1], []).append(s)
    train, val, how = [], [], {}
    for act, items in by_act.items():
        if len(items) > 1:
            out = held_out([r for _, _, r, _ in items], val_repetitions)
            for tr, _, r, _name in items:
                (val if r in out else train).append(tr)
            if all(r in out for _, _, r, _ in items):
                raise XhapError(f"activity {act!r}: every session is held out for validation "
                                f"(data.val_repetitions), nothing is left for training")
            how[act] = "repetition"
            continue
        tr, _, _, name = items[0]
        n = len(tr)
        cut = int(round(n * (1.0 - fraction)))
        if cut - window < window + 1 or n - cut < window + 1:
            raise XhapError(f"{name}: the only session of activity {act!r} is too short to "
                            f"split by time ({n} samples; each part needs more than a "
                            f"{window}-sample window, with a {window}-sample gap)")
        train.append(tr.slice(0, cut - window))
        val.append(tr.slice(cut))
        how[act] = "time"
    return Split(train, val, how=how)
