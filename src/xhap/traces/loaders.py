"""Loaders for real recordings, and one ``load_any`` that recognises a path.

* Kinaesthetic Interactions Dataset (Rodriguez-Guevara & Hernandez Gobertti, Zenodo 14924062):
  a session is ``<name>Client.csv`` (human/operator side) and ``<name>Server.csv``
  (robot/teleoperator side), columns Timestamp (microseconds), position, velocity and force for
  x, y, z, then PacketRate. The two sides have their own clocks, which can be seconds apart:
  we align them (timestamps, refined by the cross-correlation of the two position streams) and
  resample both to one 1 kHz grid on the client clock.
* TUM-style kinesthetic codec traces: columns MP_x/y/z (master position), MV_x/y/z (master
  velocity), SF_x/y/z (slave force), CSV or whitespace separated, optional time column.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bounds import DEFAULT, Bounds
from .formats import is_project_csv, load_csv, load_npz
from .schema import Trace
from .tables import TraceFileError, check_time, read_table

# ------------------------------------------------------------------ column matching by meaning

_QUANT = {"position": "pos", "pos": "pos", "p": "pos", "velocity": "vel", "vel": "vel",
          "v": "vel", "force": "force", "f": "force"}
_TIME = {"timestamp", "time", "ts", "t", "timestampus", "timeus", "times", "timems"}


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def classify(name: str) -> str | None:
    """'pos_x', 'vel_y', 'force_z', 'time', or None; e.g. 'Position X', 'pos_x', 'Fx', 'x_vel'."""
    n = _norm(name)
    if n in _TIME or n.startswith("timestamp"):
        return "time"
    for axis in "xyz":
        for q in sorted(_QUANT, key=len, reverse=True):
            if n in (q + axis, axis + q):
                return f"{_QUANT[q]}_{axis}"
    return None


KIN_ORDER = ["time", "pos_x", "pos_y", "pos_z", "vel_x", "vel_y", "vel_z", "force_x", "force_y",
             "force_z"]


@dataclass
class Side:
    t: np.ndarray      # s, own clock
    pos: np.ndarray
    vel: np.ndarray
    force: np.ndarray


def read_kinaesthetic_side(path: str | Path, expected_hz: float = 1000.0,
                           bounds: Bounds = DEFAULT) -> Side:
    path = Path(path)
    header, data, lines = read_table(path)
    if header is None:                                  # fall back to the published order
        if data.shape[1] < 10:
            raise TraceFileError(f"{path}: no header and only {data.shape[1]} columns "
                                 f"(expected Timestamp, 3 x position, velocity, force)")
        cols = {k: i for i, k in enumerate(KIN_ORDER)}
    else:
        cols = {}
        for i, h in enumerate(header):
            c = classify(h)
            if c is not None and c not in cols:
                cols[c] = i
        missing = [k for k in KIN_ORDER if k not in cols]
        if missing:
            raise TraceFileError(f"{path}: missing column(s) for {', '.join(missing)} "
                                 f"(header: {', '.join(header)})")
    t_raw = data[:, cols["time"]]
    # Timestamps are microseconds in the published files; accept seconds/ms by their spacing.
    step = float(np.median(np.diff(t_raw))) if t_raw.size > 1 else 1.0
    scale = 1e-6 if step > 50 else (1e-3 if step > 0.05 else 1.0)
    t = t_raw * scale
    check_time(path, t, lines, expected_hz)

    order = [cols[k] for k in KIN_ORDER[1:]]
    names = [header[i] if header else k for i, k in zip(order, KIN_ORDER[1:])]
    d = data[:, order]
    bounds.check_trace(path, t, d[:, 0:3], d[:, 3:6], d[:, 6:9], lines,
                       [f"'{n}'" for n in names])
    return Side(t, d[:, 0:3], d[:, 3:6], d[:, 6:9])


def _grid(t0: float, t1: float, rate: float) -> np.ndarray:
    n = int(np.floor((t1 - t0) * rate)) + 1
    return t0 + np.arange(n) / rate


def _interp(t_new, t, x):
    return np.column_stack([np.interp(t_new, t, x[:, j]) for j in range(x.shape[1])])


def estimate_offset(client: Side, server: Side, rate: float = 1000.0,
                    max_lag_s: float = 30.0) -> float:
    """server_clock - client_clock, from the first timestamps refined by the lag that best
    aligns the two position streams (the robot follows the operator's position)."""
    tc = _grid(client.t[0], client.t[-1], rate)
    ts = _grid(server.t[0], server.t[-1], rate)
    pc = _interp(tc, client.t, client.pos)
    ps = _interp(ts, server.t, server.pos)
    pc = pc - pc.mean(axis=0)
    ps = ps - ps.mean(axis=0)
    nfft = 1 << int(np.ceil(np.log2(len(tc) + len(ts))))
    corr = np.zeros(nfft)
    for j in range(3):
        corr += np.fft.irfft(np.fft.rfft(ps[:, j], nfft) * np.conj(np.fft.rfft(pc[:, j], nfft)),
                             nfft)
    lags = np.arange(nfft)
    lags[lags > nfft // 2] -= nfft
    keep = np.abs(lags) <= int(max_lag_s * rate)
    lag = lags[keep][np.argmax(corr[keep])]
    # ps[k + lag] ~ pc[k]: the client sample at tc[k] is the server sample at ts[k + lag]
    return float(server.t[0] - client.t[0] + lag / rate)


def kinaesthetic_pair(path: str | Path) -> tuple[Path, Path]:
    """Find (client, server) CSVs from either file of a pair or from their folder."""
    path = Path(path)
    if path.is_dir():
        clients = sorted(p for p in path.iterdir() if p.name.lower().endswith("client.csv"))
        if len(clients) != 1:
            raise TraceFileError(f"{path}: expected one *Client.csv, found {len(clients)}")
        client = clients[0]
    else:
        client = path
    low = client.name.lower()
    if low.endswith("server.csv"):
        server = client
        client = server.with_name(server.name[: -len("server.csv")] + _case(server, "Client"))
    elif low.endswith("client.csv"):
        server = client.with_name(client.name[: -len("client.csv")] + _case(client, "Server"))
    else:
        raise TraceFileError(f"{path}: not a Kinaesthetic *Client.csv / *Server.csv file")
    for p in (client, server):
        if not p.exists():
            alt = [q for q in p.parent.iterdir() if q.name.lower() == p.name.lower()]
            if not alt:
                raise TraceFileError(f"{p}: missing the other half of the Kinaesthetic pair")
    client = _existing(client)
    server = _existing(server)
    return client, server


def _case(p: Path, word: str) -> str:
    stem = p.name[-len("client.csv"):] if p.name.lower().endswith("client.csv") else \
        p.name[-len("server.csv"):]
    w = word if stem[0].isupper() else word.lower()
    return w + ".csv"


def _existing(p: Path) -> Path:
    if p.exists():
        return p
    return next(q for q in p.parent.iterdir() if q.name.lower() == p.name.lower())


def load_kinaesthetic(path: str | Path, rate_hz: float = 1000.0, align: str = "xcorr",
                      bounds: Bounds = DEFAULT) -> Trace:
    """Load a Kinaesthetic session: operator position/velocity from the Client side, force from
    the Server side, both on one ``rate_hz`` grid over the overlap on the client clock.

    ``align``: ``xcorr`` (timestamps refined by position cross-correlation, default) or
    ``timestamps`` (trust the two clocks as they are). ``bounds``: the physical bounds each
    side's arrays are checked against (:mod:`.bounds`).
    """
    cpath, spath = kinaesthetic_pair(path)
    client = read_kinaesthetic_side(cpath, rate_hz, bounds)
    server = read_kinaesthetic_side(spath, rate_hz, bounds)
    offset = estimate_offset(client, server, rate_hz) if align == "xcorr" else 0.0
    t0 = max(client.t[0], server.t[0] - offset)
    t1 = min(client.t[-1], server.t[-1] - offset)
    if t1 - t0 < 10.0 / rate_hz:
        raise TraceFileError(f"{cpath}: client and server recordings do not overlap "
                             f"(clock offset {offset:.3f} s)")
    t = _grid(t0, t1, rate_hz)
    meta = {"source": "kinaesthetic", "client": str(cpath), "server": str(spath),
            "clock_offset_s": offset, "align": align, "rate_hz": rate_hz,
            "activity": cpath.name[: -len("client.csv")].rstrip("_- ") or "unknown"}
    # exact sample times (t - t[0] would carry the rounding of epoch-scale timestamps)
    return Trace(np.arange(len(t)) / rate_hz, _interp(t, client.t, client.pos),
                 _interp(t, client.t, client.vel),
                 _interp(t + offset, server.t, server.force), meta)


TUM_COLUMNS = ["MP_x", "MP_y", "MP_z", "MV_x", "MV_y", "MV_z", "SF_x", "SF_y", "SF_z"]


def is_tum(path: Path) -> bool:
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                if line.strip() and not line.startswith("#"):
                    return "mp_x" in line.lower() or "mpx" in _norm(line)
    except (OSError, UnicodeDecodeError):
        return False
    return False


def load_tum(path: str | Path, rate_hz: float = 1000.0, bounds: Bounds = DEFAULT) -> Trace:
    path = Path(path)
    header, data, lines = read_table(path)
    if header is None:
        raise TraceFileError(f"{path}: missing header row with MP_x ... SF_z")
    normed = [_norm(h) for h in header]
    idx = []
    for c in TUM_COLUMNS:
        if _norm(c) not in normed:
            raise TraceFileError(f"{path}: missing column {c}")
        idx.append(normed.index(_norm(c)))
    tcol = next((i for i, h in enumerate(header) if classify(h) == "time"), None)
    if tcol is not None:
        t_raw = data[:, tcol]
        step = float(np.median(np.diff(t_raw))) if t_raw.size > 1 else 1.0
        t = t_raw * (1e-6 if step > 50 else (1e-3 if step > 0.05 else 1.0))
        t = t - t[0]
        check_time(path, t, lines, rate_hz)
    else:
        t = np.arange(data.shape[0]) / rate_hz
        if data.shape[0] < 2:
            raise TraceFileError(f"{path}: fewer than 2 samples")
    d = data[:, idx]
    bounds.check_trace(path, t, d[:, 0:3], d[:, 3:6], d[:, 6:9], lines,
                       [f"'{header[i]}'" for i in idx])
    meta = {"source": "tum", "file": str(path), "rate_hz": rate_hz,
            "activity": path.stem}
    return Trace(t, d[:, 0:3], d[:, 3:6], d[:, 6:9], meta)


def load_any(path: str | Path, rate_hz: float = 1000.0, bounds: Bounds = DEFAULT) -> Trace:
    """A project NPZ/CSV, a TUM-style file, or a Kinaesthetic session (either CSV or folder),
    its arrays checked against ``bounds``."""
    path = Path(path)
    if not path.exists():
        raise TraceFileError(f"{path}: no such file or folder")
    if path.is_dir():
        return load_kinaesthetic(path, rate_hz, bounds=bounds)
    low = path.name.lower()
    if path.suffix.lower() == ".npz":
        return load_npz(path, bounds)
    if low.endswith("client.csv") or low.endswith("server.csv"):
        return load_kinaesthetic(path, rate_hz, bounds=bounds)
    if is_project_csv(path):
        return load_csv(path, rate_hz, bounds)
    if is_tum(path):
        return load_tum(path, rate_hz, bounds)
    raise TraceFileError(f"{path}: not a recognised trace (xhap CSV/NPZ, TUM MP/MV/SF columns, "
                         f"or a Kinaesthetic *Client.csv/*Server.csv pair)")
