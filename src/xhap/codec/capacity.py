"""Capacity with coded traffic: users admitted into a band when each sends only the packets
its coder sends, scheduled per 1 ms slot.

Each user costs ``cost_u`` resource elements per packet (its diversity copies x the copy's
resource elements, as in the uncoded capacity model); the band holds ``C`` per 1 ms. A user's
packets are the sent mask of one coded session (session ``u mod S``), from a seeded cyclic
offset so that users do not send in step. Per slot the scheduler serves the backlog first and
then the slot's packets in user order (FIFO); a packet not fully served within its own slot is
*delayed* (it misses the 1 ms deadline of a 1 kHz loop). The coded capacity is the most users,
cheapest first as in the uncoded model, whose delayed share stays at most ``delay_target``.
With every user sending every slot and ``delay_target = 0`` this is exactly the uncoded
admission (tested).
"""

from __future__ import annotations

import numpy as np


def delayed_share(cost: np.ndarray, sends: np.ndarray, capacity: float) -> float:
    """The share of packets delayed past their slot. ``cost`` [n] per packet of each user,
    ``sends`` [n, T] bool (user u sends in slot t), ``capacity`` per slot."""
    n, T = sends.shape
    total = int(sends.sum())
    if total == 0:
        return 0.0
    carry, late = 0.0, 0
    cost = np.asarray(cost, np.float64)
    for t in range(T):
        c = cost[sends[:, t]]
        if c.size == 0:
            carry = max(0.0, carry - capacity)
            continue
        cum = carry + np.cumsum(c)
        late += int((cum > capacity).sum())
        carry = max(0.0, float(cum[-1]) - capacity)
    return late / total


def user_sends(masks: list[np.ndarray], n: int, rng: np.random.Generator) -> np.ndarray:
    """[n, T] the send masks of ``n`` users: user u takes session ``u mod len(masks)`` from a
    random cyclic offset (``rng``), all cut to the shortest session."""
    T = min(m.size for m in masks)
    out = np.empty((n, T), bool)
    for u in range(n):
        m = masks[u % len(masks)][:T]
        out[u] = np.roll(m, -int(rng.integers(T)))
    return out


def admitted_coded(cost_sorted: np.ndarray, sends: np.ndarray, capacity: float,
                   delay_target: float) -> int:
    """The most users of ``cost_sorted`` (ascending, the cheapest first; row u of ``sends`` is
    the u-th cheapest's traffic) whose delayed share is at most ``delay_target``, by bisection
    on the count (the share grows with the load)."""
    n = int(cost_sorted.size)
    if n == 0:
        return 0

    def ok(k: int) -> bool:
        return k == 0 or delayed_share(cost_sorted[:k], sends[:k], capacity) <= delay_target

    if ok(n):
        return n
    lo, hi = 0, n                     # ok(lo), not ok(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def coded_ceiling(masks: list[np.ndarray], rng_of, per_copy: float, capacity: float,
                  delay_target: float, most: int = 100_000) -> int | None:
    """The most coded users a band carries when every user needs a single copy: the dense-cell
    limit that the uncoded model's ceiling, floor(capacity / per_copy), is for uncoded traffic
    (it does not depend on how many users are dropped). The users send ``masks`` as in
    :func:`user_sends` with the generator ``rng_of()`` (a fresh one per call, so that user u's
    offset is the same however many users are drawn). The search starts where the mean load
    fills the band and doubles until the delay target is missed; None when the streams send
    nothing or ``most`` users still meet it (no limit below ``most``)."""
    rate = float(np.mean([m.mean() for m in masks])) if masks else 0.0
    if rate <= 0:
        return None
    n = min(int(np.ceil(capacity / per_copy / rate)) + 1, most)
    while True:
        sends = user_sends(masks, n, rng_of())
        cost = np.full(n, float(per_copy))
        if delayed_share(cost, sends, capacity) > delay_target:
            return admitted_coded(cost, sends, capacity, delay_target)
        if n >= most:
            return None
        n = min(2 * n, most)
