"""Perceptually coded haptic streams with loss restoration on top (``[codec]``; docs/codec.md).

    from xhap.codec import run_codec
    res = run_codec(traces, cfg, "deadband")               # no loss
    res = run_codec(traces, cfg, "predictive", predictor="ridge", snr_db=20.0)
    res["pooled"]["reduction"], res["pooled"]["perceptual_error"], res["per_activity"]
"""

from __future__ import annotations

import numpy as np

from ..config import Config
from ..errors import XhapError
from ..estimators import window_of
from ..estimators.loading import load_for
from ..link.loss import loss_model
from .metrics import outside_jnd, runs, stream_metrics
from .stream import Coded, code, heartbeat_samples

MODELS = ("deadband", "predictive")


def receivers(cfg: Config, model: str, predictor: str | None = None,
              restorer: str | None = None, weights_dir=None, ds=None, opener=None):
    """(predictor, restorer or None, their window, the warnings) for a codec: deadband
    predicts with the hold; predictive with ``predictor`` (default ``codec.predictor``).
    ``opener(est, name) -> est`` puts each on an inference backend (the CLI's ``--backend``;
    None: as loaded)."""
    if model not in MODELS:
        raise XhapError(f"codec model must be one of {', '.join(MODELS)}, got {model!r}")
    c = cfg.codec
    name = "zoh" if model == "deadband" else (predictor or c.predictor)
    rname = restorer if restorer is not None else c.restorer
    ho = (cfg.restoration.handover, cfg.restoration.handover_blend)
    pred, notes = load_for(name, weights_dir, ds, cfg.data.world, *ho)
    rest = None
    if rname and rname != name:
        rest, more = load_for(rname, weights_dir, ds, cfg.data.world, *ho)
        notes = notes + more
    if opener is not None:
        pred = opener(pred, name)
        rest = opener(rest, rname) if rest is not None else None
    L = max(window_of(pred, cfg.data.window),
            window_of(rest, cfg.data.window) if rest is not None else 0)
    for e in (pred, rest):
        own = getattr(e, "window", None)
        if own and int(own) != L:
            raise XhapError(f"the codec's predictor and restorer were trained with windows "
                            f"{window_of(pred, L)} and {window_of(rest, L)}: use one window")
    return pred, rest, L, notes


def run_codec(traces, cfg: Config, model: str, predictor: str | None = None,
              restorer: str | None = None, k=None, snr_db: float | None = None,
              samples: int | None = None, weights_dir=None, ds=None, stream: str = "codec",
              ks=None, opener=None) -> dict:
    """Code the sessions ``traces`` (the first ``samples`` of each; default
    ``codec.samples``, 0: all) and score them. ``snr_db``: losses from the configured loss
    model at that mean SNR (None: no loss; a loss model that is not SNR-driven ignores it).
    ``ks``: several Weber fractions at once (the streams are batched); the result then has
    one entry per k under ``"by_k"``. ``opener``: see :func:`receivers`."""
    c = cfg.codec
    pred, rest, L, notes = receivers(cfg, model, predictor, restorer, weights_dir, ds, opener)
    n = c.samples if samples is None else samples
    parts = [t if n == 0 or len(t) <= n else t.slice(0, n) for t in traces]
    if any(len(t) <= L + 1 for t in parts):
        raise XhapError(f"a session is too short to code with a window of {L}")
    grid = list(ks) if ks is not None else [c.k if k is None else k]
    rows: dict = {kk: [] for kk in grid}
    # equal lengths and keep-alive periods (in samples: the session's rate) batch together;
    # a rate measured from timestamps differs in its last digits between sessions
    key = [(len(t), heartbeat_samples(c.heartbeat_ms, t.rate_hz)) for t in parts]
    for length, hb in sorted(set(key)):
        group = [(i, t) for i, t in enumerate(parts) if key[i] == (length, hb)]
        F = np.stack([t.force for _, t in group for _ in grid])
        O = np.stack([t.operator for _, t in group for _ in grid])
        kv = np.array([kk for _ in group for kk in grid])
        lost = None
        if snr_db is not None:
            lm = loss_model(cfg.link)
            lost = np.zeros(F.shape[:2], bool)
            for j, (i, _t) in enumerate(group):
                steps = lm.lost_steps(length, cfg.seed, f"{stream}{i}", snr_db)
                lost[j * len(grid):(j + 1) * len(grid), steps] = True    # the same link
        out = code(F, O, pred, L, kv, c.a_n, hb, lost,
                   rest, c.k_vel)
        for j, (_i, t) in enumerate(group):
            for q, kk in enumerate(grid):
                s = j * len(grid) + q
                rows[kk].append((t, out, s))
    res = {kk: _score(rows[kk], L, c) for kk in grid}
    base = {"model": model, "predictor": "zoh" if model == "deadband" else
            (predictor or c.predictor), "restorer": (restorer if restorer is not None
                                                    else c.restorer) or None,
            "window": L, "snr_db": snr_db, "heartbeat_ms": c.heartbeat_ms, "a_n": c.a_n,
            "k_jnd": c.k_jnd, "warnings": notes}
    if ks is not None:
        return {**base, "by_k": {f"{kk:g}": res[kk] for kk in grid}}
    return {**base, "k": grid[0], **res[grid[0]]}


def _score(items, L: int, c) -> dict:
    per, acts, pool_runs = [], [], []
    for t, out, s in items:
        m = stream_metrics(out.displayed[s], t.force, out.sent[s], t.rate_hz, L, c.k_jnd, c.a_n)
        m["detected"] = int(out.detected[s, L:].sum())
        m["lost"] = int((out.sent[s, L:] & ~out.arrived[s, L:]).sum())
        per.append(m)
        acts.append(t.activity)
        pool_runs.append(np.round(runs(outside_jnd(out.displayed[s, L:], t.force[L:], c.k_jnd,
                                                    c.a_n)) * (1000.0 / t.rate_hz), 6))
    r = np.concatenate(pool_runs) if pool_runs else np.zeros(0)
    by = {}
    for a in dict.fromkeys(acts):
        rs = [m for m, x in zip(per, acts) if x == a]
        by[a] = _pool(rs)
    pooled = _pool(per)
    pooled.update(outage_ms_p50=float(np.percentile(r, 50)) if r.size else 0.0,
                  outage_ms_p99=float(np.percentile(r, 99)) if r.size else 0.0)
    return {"pooled": pooled, "per_activity": by}


def _pool(rows: list[dict]) -> dict:
    n = sum(r["samples"] for r in rows)
    out = {"samples": n, "packets": sum(r["packets"] for r in rows),
           "lost": sum(r["lost"] for r in rows), "detected": sum(r["detected"] for r in rows),
           "outages": sum(r["outages"] for r in rows),
           "outage_ms_max": max((r["outage_ms_max"] for r in rows), default=0.0)}
    for key in ("rate_hz", "reduction", "perceptual_error", "restoration_005",
                "restoration_01", "outage_ms_p99"):
        out[key] = float(sum(r["samples"] * r[key] for r in rows) / n) if n else 0.0
    return out


__all__ = ["Coded", "code", "heartbeat_samples", "run_codec", "receivers", "stream_metrics",
           "outside_jnd", "MODELS"]
