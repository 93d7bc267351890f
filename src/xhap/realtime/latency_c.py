"""libxhap's latency for ``xhap bench latency --backends c``: timed in C by the replay program
(docs/libxhap.md), beside the Python backends of :mod:`xhap.realtime.latency`."""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..estimators import load
from ..traces.formats import save_csv
from ..traces.simulator import simulate
from . import libxhap, native
from .bundle import write_bundle

LOST_PER_PASS = 1497       # 5,000 ticks, 3 lost every 10 from tick 10
MAX_PASSES = 200           # ~300,000 timed estimates, 1e6 ticks: seconds, 24 MB of timings
BYTES_PER_CALL = 24 * 5000 // LOST_PER_PASS + 1    # the replay's 3 float64 per tick


def passes(calls: int) -> int:
    """Passes over the session for ``calls`` timed estimates (rounded up; at most
    MAX_PASSES)."""
    return min(MAX_PASSES, max(1, -(-calls // LOST_PER_PASS)))


def bench_c(models, calls: int = 10_000, progress=None, skipped=None) -> dict:
    """libxhap's latency, measured in C by the replay program (``clock_gettime`` around each
    ``xhap_step``) on a simulated 5 s session with a burst of 3 losses every 10 ticks:
    ``MODEL/c`` the lost ticks' step (the whole estimate), with ``tick_*`` over every tick;
    ``xhap/c-split`` the lost ticks' step after ``xhap_prepare_next`` (the finish), with
    ``prepare_*`` the prepare's own figures. ``calls`` is rounded up to whole passes (1,497
    estimates each) and capped at MAX_PASSES of them; the Python backends' ``--budget-s`` does
    not apply (C is fast). Without a C compiler the models are left out (``skipped``); a build
    of our sources that fails is an error."""
    want = [m for m in models if m in libxhap.MODELS]
    if skipped is not None:
        skipped.update({f"{m}/c": "libxhap does not run it" for m in models if m not in want})
    if not want:
        return {}
    if not native.has_compiler():          # no tool: left out, like a backend that cannot open
        if skipped is not None:
            skipped.update({f"{m}/c": "no C compiler (cc or $CC)" for m in want})
        return {}
    exe = libxhap.build("replay")            # our own sources failing to build is an error
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        trace = save_csv(simulate("rb_inter", 0, 7).slice(0, 5000), Path(tmp) / "t.csv")
        repeat = str(passes(calls))
        for m in want:
            if progress:
                progress(f"{m}/c")
            b = write_bundle(load(m), Path(tmp) / f"{m}.bundle")
            runs = [("c", [])] + ([("c-split", ["--prepare"])] if m == "xhap" else [])
            for key, extra in runs:
                _, s = libxhap.replay(b, trace, "--every", "10", "--burst", "3", "--repeat",
                                      repeat, "--summary", *extra, exe=exe)
                lost, tick, prep = s["lost_step"], s["step"], s["prepare_next"]
                e = {k: lost[k] for k in ("p50_us", "p99_us", "p999_us")}
                e["calls"] = lost["n"]
                e.update({f"tick_{k}": tick[k] for k in ("p50_us", "p99_us", "p999_us")})
                if extra:
                    e.update({f"prepare_{k}": prep[k] for k in ("p50_us", "p99_us",
                                                                "p999_us")})
                out[f"{m}/{key}"] = e
    return out
