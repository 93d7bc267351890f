"""Windows for one-step (and H-step) force estimation, and splits by repetition.

For a target sample t and history length L (paper Sec. IV-A)::

    X_top = force[t-L .. t-1]           [L, 3]   the last L received forces
    X_op  = operator[t-L+1 .. t]        [L, 6]   operator states up to *and including* t
    Y     = force[t]                    [3]

The operator state at t is known when the force at t is estimated (it is measured locally).
With a rollout horizon H > 1, ``X_op`` extends to t+H-1 ([L+H-1, 6]) and ``Y`` is
force[t .. t+H-1] ([H, 3]), for scheduled teacher forcing.

Windows are strided views (``sliding_window_view``) of per-session arrays: no per-window copy
and no Python loop over windows. Sessions are never mixed inside a window.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .errors import XhapError
from .traces.schema import Trace


def window_views(force: np.ndarray, operator: np.ndarray, L: int, H: int = 1):
    """Strided views over one session.

    Returns (X_top [N, L, 3], X_op [N, L+H-1, 6], Y [N, H, 3]) with N = n - L - H + 1; window k
    targets sample t = L + k.
    """
    n = force.shape[0]
    N = n - L - H + 1
    if N <= 0:
        raise ValueError(f"session of {n} samples is too short for L={L}, H={H}")
    xt = sliding_window_view(force, L, axis=0)[:N].transpose(0, 2, 1)
    xo = sliding_window_view(operator[1:], L + H - 1, axis=0)[:N].transpose(0, 2, 1)
    y = sliding_window_view(force[L:], H, axis=0)[:N].transpose(0, 2, 1)
    return xt, xo, y


@dataclass
class Split:
    """Sessions (or parts of sessions) for training, model selection and the reported results.

    ``val`` is what model selection sees (early stopping, the best epoch); ``test`` is what is
    reported. ``test`` None means the same sessions as ``val`` (``val_is_test``: a two-way
    split, flagged wherever it is reported; the built-in dataset is split three ways, train /
    selection / reported repetitions, and so is a user's dataset with three or more
    repetitions per activity). ``how`` says per activity how it was split:
    ``"repetition"`` or ``"time"`` (one session cut in two with a gap of a window).
    """

    train: list[Trace]
    val: list[Trace]
    test: list[Trace] | None = None
    how: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.test is None:
            self.test = self.val

    @property
    def val_is_test(self) -> bool:
        return self.test is self.val


def prepare(traces: list[Trace], trim_head: int, trim_tail: int,
            val_repetitions, test_repetitions=()) -> Split:
    """Trim activation/shutdown transients, then split by repetition (never inside a session):
    sessions whose ``meta["repetition"]`` is in ``test_repetitions`` are reported, those in
    ``val_repetitions`` select (early stopping, best epoch), the rest train. No
    ``test_repetitions``: the selection sessions are also the reported ones (``val_is_test``)."""
    val_reps, test_reps = set(val_repetitions), set(test_repetitions)
    if val_reps & test_reps:
        raise XhapError(f"repetitions {sorted(val_reps & test_reps)} are both selection and "
                        f"test: selection would see the reported data")
    train, val, test = [], [], []
    for tr in traces:
        if trim_head + trim_tail >= len(tr):
            raise XhapError(f"data.trim_head + data.trim_tail ({trim_head} + {trim_tail}) "
                            f"removes the whole {len(tr)}-sample session {tr.activity}")
        tt = tr.trimmed(trim_head, trim_tail)
        rep = int(tr.meta.get("repetition", 0))
        (test if rep in test_reps else val if rep in val_reps else train).append(tt)
    return Split(train, val, test if test_reps else None)


class WindowSet:
    """All windows of several sessions, addressable by a flat index, gathered in batches.

    ``gather(idx)`` returns float32 arrays (X_top [B, L, 3], X_op [B, L+H-1, 6], Y [B, H, 3]) in
    newtons and SI units; normalisation is the estimator's business, so metrics stay in N.
    """

    def __init__(self, traces: list[Trace], L: int, H: int = 1, stride: int = 1):
        self.L, self.H = L, H
        self.traces = traces
        self.views = [window_views(t.force.astype(np.float32), t.operator.astype(np.float32),
                                   L, H) for t in traces]
        counts = np.array([v[0].shape[0] for v in self.views])
        self.session = np.repeat(np.arange(len(traces)), counts)
        self.local = np.concatenate([np.arange(c) for c in counts])
        if stride > 1:
            self.session, self.local = self.session[::stride], self.local[::stride]
        self.activity = np.array([traces[s].activity for s in range(len(traces))])

    def __len__(self) -> int:
        return int(self.session.shape[0])

    def gather(self, idx: np.ndarray):
        idx = np.asarray(idx)
        s, k = self.session[idx], self.local[idx]
        xt = np.empty((idx.size, self.L, 3), np.float32)
        xo = np.empty((idx.size, self.L + self.H - 1, 6), np.float32)
        y = np.empty((idx.size, self.H, 3), np.float32)
        for j in np.unique(s):                 # loop over sessions, not windows
            m = s == j
            vt, vo, vy = self.views[j]
            xt[m], xo[m], y[m] = vt[k[m]], vo[k[m]], vy[k[m]]
        return xt, xo, y

    def torch_dataset(self):
        """A ``torch.utils.data.Dataset`` over these windows (tensors, one window per item)."""
        import torch
        from torch.utils.data import Dataset

        ws = self

        class _DS(Dataset):
            def __len__(self):
                return len(ws)

            def __getitem__(self, i):
                xt, xo, y = ws.gather(np.array([i]))
                return torch.from_numpy(xt[0]), torch.from_numpy(xo[0]), torch.from_numpy(y[0])

        return _DS()


def fingerprint(traces) -> str:
    """A short hash of sessions: what weights trained on them saw (a dataset's and a weights
    manifest's ``dataset`` field). It covers each session's activity and every sample of its
    time, position, velocity and force, at float32 precision (so that an edit of any one value
    shows, while the last-bit differences of float64 maths between machines do not)."""
    h = hashlib.blake2b(digest_size=16)
    for t in traces:
        h.update(str(t.meta.get("activity")).encode() + b"\0")
        for a in (t.t, t.pos, t.vel, t.force):
            h.update(np.ascontiguousarray(a, np.float32).tobytes())
    return h.hexdigest()[:16]
