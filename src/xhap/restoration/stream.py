"""Map a long run of packet steps onto the evaluation traces.

The steps cycle through the concatenated sessions (segments); every pass through a segment
starts with an empty buffer (a session is a connection of its own). Step t lands on segment s
at local index k of pass q.
"""

from __future__ import annotations

import numpy as np


class Stream:
    def __init__(self, segments: list[tuple[np.ndarray, np.ndarray]]):
        """segments: (force [n_s, 3], operator [n_s, 6]) per session."""
        self.segments = [(np.asarray(f, np.float32), np.asarray(o, np.float32))
                         for f, o in segments]
        self.lengths = np.array([f.shape[0] for f, _ in self.segments])
        self.starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        self.total = int(self.lengths.sum())
        # all segments end to end: windows never cross a boundary (they start L into a segment)
        self.force = np.concatenate([f for f, _ in self.segments])
        self.operator = np.concatenate([o for _, o in self.segments])

    @classmethod
    def from_traces(cls, traces) -> Stream:
        return cls([(t.force, t.operator) for t in traces])

    def split(self, lost_steps: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
        """{(pass, segment): sorted local indices of the lost steps}."""
        lost_steps = np.asarray(lost_steps, dtype=np.int64)
        q, p = np.divmod(lost_steps, self.total)
        s = np.searchsorted(self.starts, p, side="right") - 1
        k = p - self.starts[s]
        key = q * len(self.segments) + s
        order = np.lexsort((k, key))
        key, k, q, s = key[order], k[order], q[order], s[order]
        out = {}
        if key.size == 0:
            return out
        cuts = np.flatnonzero(np.diff(key)) + 1
        for a, b in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [key.size]])):
            out[(int(q[a]), int(s[a]))] = k[a:b]
        return out
