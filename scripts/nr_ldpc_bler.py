"""Simulate the 5G NR LDPC block error rate of one packet with Sionna, for every MCS of the
config, and write the table the link model reads (``src/xhap/link/tables/nr_ldpc_bler.json``).

    python scripts/nr_ldpc_bler.py [--mcs qpsk:0.602,16qam:0.658] [--step-db 0.25]
                                   [--max-blocks 20000] [--min-errors 100] [--threads 2]

Per MCS: K = ``link.packet_bits`` information bits, N = the multiple of b(M) nearest K / R coded
bits (TS 38.212 encoder with rate matching, ``LDPC5GEncoder(K, N)``), Gray QAM, AWGN at Es/N0,
exact-LLR ("app") demapping, belief propagation (boxplus-phi, 20 iterations, flooding). The SNR
grid starts where every block fails and steps by ``--step-db``; each point runs batches of
``--batch`` blocks until ``--min-errors`` block errors or ``--max-blocks`` blocks; the sweep
ends at the first point without an error or below ``--target`` BLER. Needs the ``sionna``
extra (``pip install -e ".[sionna]"``); the runtime does not.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from xhap.config import MCS_BITS, Config, parse_mcs
from xhap.io import write_json
from xhap.link.nr_ldpc import TABLE


def coded_bits(k: int, rate: float, bits: int) -> int:
    return max(bits, int(round(k / rate / bits)) * bits)


def simulate_point(parts, k: int, esno_db: float, batch: int, max_blocks: int,
                   min_errors: int) -> tuple[int, int]:
    import torch

    src, enc, mapper, demapper, channel, dec = parts
    no = torch.tensor(10.0 ** (-esno_db / 10.0))
    blocks = errors = 0
    with torch.no_grad():
        while blocks < max_blocks and errors < min_errors:
            u = src([batch, k])
            y = channel(mapper(enc(u)), no)
            uh = dec(demapper(y, no))
            errors += int((uh != u).any(dim=1).sum())
            blocks += batch
    return blocks, errors


def build(item: str, k: int, a):
    """(source, encoder, mapper, demapper, channel, decoder) for one MCS; ``a.seed`` seeds
    Sionna's and torch's generators."""
    import sionna
    import torch
    from sionna.phy.channel import AWGN
    from sionna.phy.fec.ldpc import LDPC5GDecoder, LDPC5GEncoder
    from sionna.phy.mapping import BinarySource, Demapper, Mapper

    mcs, rate = parse_mcs(item)
    b = MCS_BITS[mcs]
    n = coded_bits(k, rate, b)
    sionna.phy.config.seed = a.seed
    torch.manual_seed(a.seed)
    enc = LDPC5GEncoder(k, n, num_bits_per_symbol=b)
    dec = LDPC5GDecoder(enc, cn_update="boxplus-phi", num_iter=a.iterations, hard_out=True)
    const = "pam" if mcs == "bpsk" else "qam"
    return (BinarySource(), enc, Mapper(const, b), Demapper("app", const, b), AWGN(), dec)


def run_mcs(item: str, k: int, a) -> dict:
    mcs, rate = parse_mcs(item)
    b = MCS_BITS[mcs]
    n = coded_bits(k, rate, b)
    parts = build(item, k, a)
    # start where a quick probe fails every block, from the capacity-ish guess downwards
    s = round((10 * np.log10(2 ** (b * rate) - 1) - 2.0) / a.step_db) * a.step_db
    while simulate_point(parts, k, s, 200, 200, 200)[1] < 200:
        s -= 1.0
    rows = []
    while True:
        t = time.perf_counter()
        blocks, errors = simulate_point(parts, k, s, a.batch, a.max_blocks, a.min_errors)
        rows.append((s, errors / blocks, blocks, errors))
        print(f"{item}: Es/N0 {s:6.2f} dB  BLER {errors / blocks:.3e}  ({errors}/{blocks}, "
              f"{time.perf_counter() - t:.0f} s)", flush=True)
        if errors == 0 or errors / blocks < a.target:
            break
        s = round(s + a.step_db, 4)
    return {"mcs": mcs, "code_rate": rate, "k": k, "n": n, "snr_db": [r[0] for r in rows],
            "bler": [r[1] for r in rows], "blocks": [r[2] for r in rows],
            "errors": [r[3] for r in rows]}


def main() -> None:
    cfg = Config()
    E = cfg.experiments
    default = ",".join(dict.fromkeys([*E.min_snr_mcs, *E.mcs_list]))
    ap = argparse.ArgumentParser()
    ap.add_argument("--mcs", default=default)
    ap.add_argument("--k", type=int, default=cfg.link.packet_bits)
    ap.add_argument("--step-db", type=float, default=0.25)
    ap.add_argument("--batch", type=int, default=2000)
    ap.add_argument("--max-blocks", type=int, default=20_000)
    ap.add_argument("--min-errors", type=int, default=100)
    ap.add_argument("--target", type=float, default=1e-5)
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=cfg.seed)
    ap.add_argument("--out", default=str(TABLE))
    a = ap.parse_args()
    import sionna
    import torch

    if a.threads:
        torch.set_num_threads(a.threads)
    old = {}
    try:
        old = {(e["mcs"], e["code_rate"], e["k"]): e
               for e in json.loads(open(a.out).read())["entries"]}
    except (OSError, ValueError, KeyError):
        pass
    for item in a.mcs.split(","):
        e = run_mcs(item, a.k, a)
        old[(e["mcs"], e["code_rate"], e["k"])] = e
        write_json(a.out, {"sionna_version": sionna.__version__, "torch_version":
                           torch.__version__, "channel": "AWGN, Es/N0",
                           "decoder": {"cn_update": "boxplus-phi", "num_iter": a.iterations,
                                       "schedule": "flooding", "demapping": "app"},
                           "max_blocks": a.max_blocks, "min_errors": a.min_errors,
                           "seed": a.seed, "entries": list(old.values())})


if __name__ == "__main__":
    main()
