"""5G NR LDPC block error rates from a shipped table (``[link.fec] model = "nr-ldpc"``).

``scripts/nr_ldpc_bler.py`` simulates, with Sionna (TS 38.212 LDPC encoder and rate matching,
Gray QAM, AWGN, exact-LLR demapping, belief-propagation decoding), the BLER of one packet of
K = ``link.packet_bits`` information bits rate-matched to N = K / R coded bits, for every MCS
of the config, and writes ``tables/nr_ldpc_bler.json`` (the Sionna version, the decoder
settings and the blocks and errors of every point). The runtime needs only that table.
The low-BLER points of each entry (from its ``quick_from_db`` on) were decoded with a
10-iteration first pass and the full 20 iterations only for the blocks it got wrong, i.e. a
decoder that stops early once the block is decoded (``quick_check`` in the entry counts the
blocks where a decoder without that stop would have failed later).

The link model maps each packet's post-combining SNR (Es/N0, dB) to a loss probability:

* inside the measured range: linear interpolation of log10(BLER) in dB;
* below it: 1 (the table starts at an SNR where every simulated block failed);
* above it: the log-linear slope of the last two points with at least
  :data:`TAIL_MIN_ERRORS` block errors (the points past them rest on a handful of errors and
  would give a noise slope), continued from the last point with an error (LDPC waterfalls at
  this blocklength fall a decade in a fraction of a dB; a zero there would make every packet
  above the last point lossless). This tail is a model, not a measurement:
  ``measured_to_db`` in :func:`describe` says where the measurement ends.

:func:`bler` (the ``xhap link bler --snr-db`` query) refuses an SNR outside the measured range
with one clear error instead.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from ..errors import XhapError
from .fec import FECS

TABLE = Path(__file__).resolve().parent / "tables" / "nr_ldpc_bler.json"
TAIL_MIN_ERRORS = 10         # errors a point needs to set the slope of the extrapolated tail


@dataclass(frozen=True)
class BlerTable:
    mcs: str
    code_rate: float
    k: int
    n: int
    snr_db: np.ndarray          # [P] Es/N0 (dB), increasing
    bler: np.ndarray            # [P] measured block error rate (0 where no error was seen)
    blocks: np.ndarray          # [P] blocks simulated
    errors: np.ndarray          # [P] block errors seen

    @property
    def measured(self) -> tuple[float, float]:
        return float(self.snr_db[0]), float(self.snr_db[-1])

    @cached_property
    def curve(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(SNR dB, log10 BLER, tail slope in decades per dB) of the loss model, computed once:
        the points with errors, made non-increasing in SNR (Monte Carlo noise near the end of
        the table must not make the loss probability rise with SNR: the min-SNR bisection
        relies on it), and the slope of the last two with >= TAIL_MIN_ERRORS errors."""
        keep = np.flatnonzero(self.bler[:_last_error(self) + 1] > 0)
        x = self.snr_db[keep]
        y = np.minimum.accumulate(np.log10(self.bler[keep]))
        solid = np.flatnonzero(self.errors[keep] >= TAIL_MIN_ERRORS)
        a, b = (solid[-2], solid[-1]) if solid.size >= 2 else (len(x) - 2, len(x) - 1)
        return x, y, min((y[b] - y[a]) / (x[b] - x[a]), -1e-3)


def _key(mcs: str, code_rate: float, k: int) -> str:
    return f"{mcs}:{code_rate:.3f}:{k}"


@lru_cache(maxsize=4)
def _load(path: str) -> tuple[dict, dict]:
    p = Path(path)
    if not p.exists():
        raise XhapError(f"{p}: NR-LDPC BLER table not found (python scripts/nr_ldpc_bler.py "
                        f"writes it)")
    try:
        raw = json.loads(p.read_text())
        tables = {}
        for e in raw["entries"]:
            t = BlerTable(e["mcs"], float(e["code_rate"]), int(e["k"]), int(e["n"]),
                          np.asarray(e["snr_db"], float), np.asarray(e["bler"], float),
                          np.asarray(e["blocks"], np.int64), np.asarray(e["errors"], np.int64))
            if (t.snr_db.ndim != 1 or t.snr_db.size < 2 or not np.all(np.diff(t.snr_db) > 0)
                    or t.bler.shape != t.snr_db.shape or np.any(t.bler < 0)
                    or np.any(t.bler > 1)):
                raise ValueError(f"entry {e['mcs']}:{e['code_rate']} is malformed")
            tables[_key(t.mcs, t.code_rate, t.k)] = t
        meta = {k: v for k, v in raw.items() if k != "entries"}
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, UnicodeDecodeError) as exc:
        raise XhapError(f"{p}: corrupt NR-LDPC BLER table: {exc}") from None
    return tables, meta


def table_for(mcs: str, code_rate: float, k: int, path: str | Path | None = None) -> BlerTable:
    """The table entry of one MCS, code rate and packet size; one clear error if there is
    none (``scripts/nr_ldpc_bler.py --mcs ...`` simulates it)."""
    tables, _ = _load(str(path or TABLE))
    t = tables.get(_key(mcs, code_rate, k))
    if t is None:
        have = ", ".join(sorted(tables)) or "none"
        raise XhapError(f"no NR-LDPC BLER table for {mcs} R = {code_rate:g}, K = {k} "
                        f"(have {have}; python scripts/nr_ldpc_bler.py --mcs {mcs}:{code_rate:g} "
                        f"adds it)")
    return t


def metadata(path: str | Path | None = None) -> dict:
    return _load(str(path or TABLE))[1]


def bler(t: BlerTable, snr_db):
    """Measured BLER at ``snr_db`` (log-domain interpolation); refuses SNRs outside the
    measured range and the points past the last block error."""
    s = np.asarray(snr_db, float)
    last = _last_error(t)
    lo, hi = t.snr_db[0], t.snr_db[last]
    if np.any(s < lo) or np.any(s > hi):
        raise XhapError(f"SNR outside the NR-LDPC BLER table of {t.mcs} R = {t.code_rate:g}: "
                        f"it is measured from {lo:g} to {hi:g} dB Es/N0")
    return 10.0 ** np.interp(s, t.snr_db[:last + 1], np.log10(t.bler[:last + 1]))


def _last_error(t: BlerTable) -> int:
    nz = np.flatnonzero(t.bler > 0)
    if nz.size < 2:
        raise XhapError(f"NR-LDPC BLER table of {t.mcs} R = {t.code_rate:g} has fewer than two "
                        f"points with errors")
    return int(nz[-1])


def loss_probability(t: BlerTable, snr_db):
    """Packet loss probability at post-combining SNR ``snr_db`` (any shape): interpolated
    inside the table, 1 below it, the last measured log-slope continued above it."""
    s = np.asarray(snr_db, dtype=np.float64)
    x, y, slope = t.curve
    out = np.interp(s, x, y)
    tail = s > x[-1]
    out = np.where(tail, y[-1] + slope * (s - x[-1]), out)
    out = np.where(s < x[0], 0.0, out)
    with np.errstate(under="ignore"):
        return np.minimum(10.0 ** np.minimum(out, 0.0), 1.0)


def describe(t: BlerTable) -> dict:
    """What ``xhap link bler --json`` prints."""
    return {"mcs": t.mcs, "code_rate": t.code_rate, "k": t.k, "n": t.n,
            "snr_db": t.snr_db.tolist(), "bler": t.bler.tolist(), "blocks": t.blocks.tolist(),
            "errors": t.errors.tolist(), "measured_to_db": float(t.snr_db[_last_error(t)])}


@FECS.register("nr-ldpc")
class NrLdpcFec:
    """``link.fec.model = "nr-ldpc"``: the shipped Sionna BLER table of the link's MCS, code
    rate and packet size, at the packet's Es/N0 (an Eb/N0 SNR definition is converted)."""

    def per(self, snr_db, link):
        s = snr_db
        if link.snr_definition == "eb_n0":       # the table is in Es/N0 = Eb/N0 * b R
            s = s + 10.0 * np.log10(link.spectral_efficiency)
        return loss_probability(table_for(link.mcs, link.code_rate, link.packet_bits), s)
