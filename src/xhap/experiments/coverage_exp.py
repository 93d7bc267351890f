"""Coverage probability versus cell-edge distance and d_max at p_cov = 0.99 (fig. cell-edge)."""

from __future__ import annotations

from ..coverage.budget import coverage_curve, d_max
from .runtime import BASELINE, Runtime


def cell_edge(rt: Runtime, min_snr: dict) -> dict:
    """Uses the QPSK minimum SNRs at ``experiments.coverage_threshold``."""
    cfg = rt.cfg
    T = cfg.experiments.coverage_threshold
    key = next(iter(min_snr))
    rows = {}
    for name, entries in min_snr[key].items():
        if name == "deployable":
            continue
        e = min(entries, key=lambda r: abs(r["threshold"] - T))
        snr = e["min_snr_db"]
        d, p = coverage_curve(snr, cfg.coverage)
        rows[name] = {"snr_req_db": snr, "d_max_m": d_max(snr, cfg.coverage),
                      "distance_m": d.tolist(), "p_cov": p.tolist()}
    base = rows.get(BASELINE, {}).get("d_max_m")
    for r in rows.values():
        r["gain_vs_baseline"] = (r["d_max_m"] / base - 1.0) if base else float("nan")
    return {"mcs": key, "threshold": T, "target": cfg.coverage.target, "models": rows}
