"""Three-way splits of a dataset: train / select / test.

Selection (early stopping, the best epoch, ``--model best``, any recipe search) never sees the
reported (test) part. Per activity:

- several sessions: the repetitions in ``test_repetitions`` (else the last one) are the test
  part; the repetitions in ``val_repetitions`` among the rest select, if that leaves a session
  to train on; otherwise the selection windows are carved from the end of every training
  session (its last ``fraction``, after a gap of a window);
- one session: cut by time into train | gap | select | gap | test, the test part its last
  ``fraction``, the selection part the last ``fraction`` of what is before it.

A gap of ``window`` samples separates the parts cut from one session, so no window (whose
history is the ``window`` samples before its target) spans two parts.
"""

from __future__ import annotations

from ..errors import XhapError
from ..traces.schema import Trace
from ..windows import Split


def held_out(reps: list[int], wanted) -> set[int]:
    """The repetitions of one activity in ``wanted``, or, where it has none of them, its
    last one."""
    chosen = {r for r in reps if r in set(wanted)}
    return chosen or {max(reps)}


def cut_tail(tr: Trace, fraction: float, window: int, what: str) -> tuple[Trace, Trace]:
    """(head, tail) of one session: the tail its last ``fraction``, the head what is before it
    up to a gap of ``window`` samples. Raises when either part cannot hold a window."""
    n = len(tr)
    cut = int(round(n * (1.0 - fraction)))
    if cut - window < window + 1 or n - cut < window + 1:
        raise XhapError(f"{what}: too short to split by time ({n} samples; each part needs "
                        f"more than a {window}-sample window, with a {window}-sample gap)")
    return tr.slice(0, cut - window), tr.slice(cut)


def split_sessions(sessions: list[tuple[Trace, str, int, str]], val_repetitions,
                   window: int, fraction: float = 0.25, test_repetitions=()) -> Split:
    """``sessions``: (trimmed trace, activity, repetition, name) in dataset order.

    Returns the three-way :class:`~xhap.windows.Split`; ``how[activity]`` says how its parts
    were made (``"repetition"``, ``"repetition, selection by time"`` or ``"time"``)."""
    by_act: dict[str, list] = {}
    for s in sessions:
        by_act.setdefault(s[1], []).append(s)
    train, val, test, how = [], [], [], {}
    for act, items in by_act.items():
        if len(items) == 1:
            tr, _, _, name = items[0]
            rest, t = cut_tail(tr, fraction, window, f"{name} (the only session of {act!r})")
            tr_part, v = cut_tail(rest, fraction, window,
                                  f"{name} (the only session of {act!r}, before its test part)")
            train.append(tr_part), val.append(v), test.append(t)
            how[act] = "time"
            continue
        reps = [r for _, _, r, _ in items]
        out = held_out(reps, test_repetitions or val_repetitions)
        rest = [s for s in items if s[2] not in out]
        if not rest:
            raise XhapError(f"activity {act!r}: every session is held out for testing "
                            f"(data.test_repetitions), nothing is left for training")
        test.extend(s[0] for s in items if s[2] in out)
        sel = {r for _, _, r, _ in rest if r in set(val_repetitions)}
        if sel and len(sel) < len({s[2] for s in rest}):
            for tr, _, r, _ in rest:
                (val if r in sel else train).append(tr)
            how[act] = "repetition"
            continue
        for tr, _, _, name in rest:            # carve selection from each training session
            h, v = cut_tail(tr, fraction, window, f"{name} (selection part)")
            train.append(h), val.append(v)
        how[act] = "repetition, selection by time"
    return Split(train, val, test, how=how)
