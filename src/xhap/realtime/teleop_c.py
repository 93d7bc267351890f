"""The UDP teleoperation demo with libxhap as the operator (``xhap teleop demo --backend c``).

The teleoperator and the loss emulator run in their child process as in
:func:`xhap.realtime.teleop.demo`; the operator's 1 kHz loop is the C program ``xhap-operator``
(``native/operator.c``: the loop of :func:`~xhap.realtime.teleop.operate` on ``xhap_step`` /
``xhap_prepare_next``), handed the bound socket and the start time. The same arrivals are
then replayed offline through :class:`~xhap.realtime.Restorer` with the receiver's Python
estimator (xhap: the native kernel, the library's own): ``online_equals_offline`` says whether
every rendered force is the same, bit for bit.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..errors import XhapError
from ..traces.formats import load_csv, save_csv
from . import libxhap
from .bundle import is_xhap, write_bundle
from .native import NativeXHap
from .restorer import Restorer
from .teleop import Counters, OperatorLog, figures, with_peer


def run_operator(exe: Path, bundle: Path, trace_csv: Path, sock, t0: float, ticks: int,
                 slack_s: float) -> OperatorLog:
    """Run ``xhap-operator`` on ``sock`` (inherited) from ``t0``; its log."""
    fd = sock.fileno()
    try:
        r = subprocess.run([str(exe), str(bundle), str(trace_csv), "--fd", str(fd), "--t0",
                            repr(t0), "--ticks", str(ticks), "--slack-us",
                            str(int(slack_s * 1e6))], pass_fds=(fd,), capture_output=True,
                           text=True, timeout=60 + ticks / 1000)
    except subprocess.TimeoutExpired:
        raise XhapError("xhap-operator did not finish") from None
    if r.returncode != 0:
        raise XhapError((r.stderr.strip().splitlines() or ["xhap-operator failed"])[-1])
    rows = np.loadtxt(r.stdout.splitlines(), delimiter=",", ndmin=2)
    info = json.loads(r.stderr.strip().splitlines()[-1])
    c = Counters(**{k: int(info[k]) for k in ("datagrams", "malformed", "foreign", "duplicate",
                                              "inconsistent", "late", "stale", "accepted")})
    return OperatorLog(rows[:, 1].astype(bool), np.zeros(len(rows), bool),
                       rows[:, 2:5].astype(np.float32),
                       [ns / 1e3 for ns in info["lost_step_ns"]], c)


def demo_c(trace, estimator, window: int, drop: np.ndarray, threshold: float = 0.1,
           slack_s: float = 2e-3) -> dict:
    """Teleoperator -> emulator -> libxhap operator on loopback; the demo's figures.
    ``estimator``: a loaded receiver (:func:`xhap.estimators.load`), written as the bundle."""
    n = drop.size
    force = trace.force[:n].astype(np.float32)
    exe = libxhap.build("operator")
    with tempfile.TemporaryDirectory() as tmp:
        bundle = write_bundle(estimator, Path(tmp) / "receiver.bundle", window)
        csv = save_csv(trace.slice(0, n), Path(tmp) / "trace.csv")
        log, sent, stats = with_peer(
            {"force": force, "drop": np.asarray(drop, bool)}, estimator, window,
            lambda sock, t0: run_operator(exe, bundle, csv, sock, t0, n, slack_s))
        # the operator states as the C program read them (rounded in the CSV)
        ops = load_csv(csv).operator
    # the same arrivals offline, through the Python receiver (xhap: the library's own kernel)
    ref = NativeXHap.from_estimator(estimator) if is_xhap(estimator) else estimator
    r = Restorer(ref, None if getattr(ref, "window", None) else window)
    off = np.empty((n, 3), np.float32)
    for i in range(n):
        log.estimated[i] = bool(log.lost[i] and r.filled)
        off[i] = r.step(None if log.lost[i] else force[i], ops[i])
    return figures(log, sent, stats, force, threshold,
                   online_equals_offline=bool(np.array_equal(log.rendered, off)))
