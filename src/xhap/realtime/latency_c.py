"""libxhap's latency for ``xhap bench latency --backends c``: timed in C by the replay program
(docs/libxhap.md), beside the Python backends of :mod:`xhap.realtime.latency`."""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..errors import XhapError
from ..estimators import load
from ..traces.formats import save_csv
from ..traces.simulator import simulate
from . import libxhap
from .bundle import write_bundle


def bench_c(models, calls: int = 10_000, progress=None, skipped=None) -> dict:
    """libxhap's latency, measured in C by the replay program (``clock_gettime`` around each
    ``xhap_step``) on a simulated 5 s session with a burst of 3 losses every 10 ticks:
    ``MODEL/c`` the lost ticks' step (the whole estimate), with ``tick_*`` over every tick;
    ``xhap/c-split`` the lost ticks' step after ``xhap_prepare_next`` (the finish), with
    ``prepare_*`` the prepare's own figures."""
    want = [m for m in models if m in libxhap.MODELS]
    if skipped is not None:
        skipped.update({f"{m}/c": "libxhap does not run it" for m in models if m not in want})
    if not want:
        return {}
    try:
        exe = libxhap.build("replay")
    except XhapError as exc:
        if skipped is not None:
            skipped.update({f"{m}/c": str(exc) for m in want})
        return {}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        trace = save_csv(simulate("rb_inter", 0, 7).slice(0, 5000), Path(tmp) / "t.csv")
        repeat = str(max(1, -(-calls // 1500)))       # 1,500 lost ticks per pass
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
