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

Speed: every block first goes through a 10-iteration decoder (``--quick-iterations``); only the
blocks it gets wrong are decoded again by the 20-iteration one, about twice the blocks per
second at low BLER. A block the short pass decodes correctly is counted correct; the run checks
that assumption on ``--check-blocks`` blocks per MCS (both decoders on every block; where
``--extend`` resumes, else at the sweep's last point with errors) and records the SNR and the
count of "short right, full wrong" blocks in the entry (``quick_check``). ``--extend`` keeps
an existing table's points before the first one short of ``--min-errors`` and goes on from
there with the new budget.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from xhap.config import MCS_BITS, Config, parse_mcs
from xhap.io import write_json
from xhap.link.nr_ldpc import TABLE


def coded_bits(k: int, rate: float, bits: int) -> int:
    return max(bits, int(round(k / rate / bits)) * bits)


def simulate_point(parts, k: int, esno_db: float, batch: int, max_blocks: int,
                   min_errors: int, quick=None) -> tuple[int, int]:
    """(blocks, block errors) at Es/N0 ``esno_db`` with the full decoder of ``parts``.

    ``quick``: a decoder with fewer iterations run first; only the blocks it gets wrong go
    through the full decoder (from the same LLRs, so their outcome is the full decoder's).
    A block the short decoder gets right counts as right: it could only differ if the full
    decoder moved away from the transmitted codeword after reaching it, which
    :func:`quick_check` counts."""
    import torch

    src, enc, mapper, demapper, channel, dec = parts
    no = torch.tensor(10.0 ** (-esno_db / 10.0))
    blocks = errors = 0
    with torch.no_grad():
        while blocks < max_blocks and errors < min_errors:
            u = src([batch, k])
            llr = demapper(channel(mapper(enc(u)), no), no)
            if quick is None:
                bad = (dec(llr) != u).any(dim=1)
            else:
                bad = (quick(llr) != u).any(dim=1)
                if bool(bad.any()):
                    bad[bad.clone()] = (dec(llr[bad]) != u[bad]).any(dim=1)
            errors += int(bad.sum())
            blocks += batch
    return blocks, errors


def quick_check(parts, quick, k: int, esno_db: float, blocks: int, batch: int) -> dict:
    """Blocks the short decoder gets right but the full one gets wrong, at ``esno_db``."""
    import torch

    src, enc, mapper, demapper, channel, dec = parts
    no = torch.tensor(10.0 ** (-esno_db / 10.0))
    done = flips = 0
    with torch.no_grad():
        while done < blocks:
            u = src([batch, k])
            llr = demapper(channel(mapper(enc(u)), no), no)
            ok = ~(quick(llr) != u).any(dim=1)
            flips += int(((dec(llr) != u).any(dim=1) & ok).sum())
            done += batch
    return {"snr_db": esno_db, "blocks": done, "quick_right_full_wrong": flips}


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


def quick_decoder(parts, iterations: int):
    """The decoder of ``parts`` with ``iterations`` iterations (None when 0: no first pass)."""
    from sionna.phy.fec.ldpc import LDPC5GDecoder

    if iterations <= 0:
        return None
    return LDPC5GDecoder(parts[1], cn_update="boxplus-phi", num_iter=iterations, hard_out=True)


def kept_rows(old: dict | None, min_errors: int) -> list[tuple]:
    """The rows of an earlier entry before the first one short of ``min_errors`` errors
    (``--extend`` re-simulates from that one)."""
    if not old:
        return []
    rows = list(zip(old["snr_db"], old["bler"], old["blocks"], old["errors"]))
    short = [i for i, r in enumerate(rows) if r[3] < min_errors]
    return rows[:short[0]] if short else rows


def run_mcs(item: str, k: int, a, old: dict | None = None) -> dict:
    mcs, rate = parse_mcs(item)
    b = MCS_BITS[mcs]
    n = coded_bits(k, rate, b)
    parts = build(item, k, a)
    quick = quick_decoder(parts, a.quick_iterations)
    rows = kept_rows(old, a.min_errors) if a.extend else []
    first_new = 0
    if rows:
        s = round(rows[-1][0] + a.step_db, 4)
        first_new = len(rows)
    else:
        # start where a quick probe fails every block, from the capacity-ish guess downwards
        s = round((10 * np.log10(2 ** (b * rate) - 1) - 2.0) / a.step_db) * a.step_db
        while simulate_point(parts, k, s, 200, 200, 200)[1] < 200:
            s -= 1.0
    check = None
    if quick is not None and a.check_blocks and rows:     # where --extend resumes
        check = quick_check(parts, quick, k, s, a.check_blocks, a.batch)
        print(f"{item}: quick check {check}", flush=True)
    while True:
        t = time.perf_counter()
        blocks, errors = simulate_point(parts, k, s, a.batch, a.max_blocks, a.min_errors, quick)
        rows.append((s, errors / blocks, blocks, errors))
        print(f"{item}: Es/N0 {s:6.2f} dB  BLER {errors / blocks:.3e}  ({errors}/{blocks}, "
              f"{time.perf_counter() - t:.0f} s)", flush=True)
        if errors == 0 or errors / blocks < a.target:
            break
        s = round(s + a.step_db, 4)
    if quick is not None and a.check_blocks and check is None:
        # a fresh sweep: check at its last point with errors (the lowest BLER measured)
        last = next(r for r in reversed(rows) if r[3] > 0)
        check = quick_check(parts, quick, k, last[0], a.check_blocks, a.batch)
        print(f"{item}: quick check {check}", flush=True)
    e = {"mcs": mcs, "code_rate": rate, "k": k, "n": n, "snr_db": [r[0] for r in rows],
         "bler": [r[1] for r in rows], "blocks": [r[2] for r in rows],
         "errors": [r[3] for r in rows]}
    if quick is not None:
        # the points from quick_from_db on were decoded with the first pass (the earlier
        # ones of an extended entry keep how they were decoded)
        e["quick_iterations"] = a.quick_iterations
        e["quick_from_db"] = rows[first_new][0]
        if check is not None:
            e["quick_check"] = check
    return e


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
    ap.add_argument("--quick-iterations", type=int, default=10,
                    help="a first pass with this many iterations; 0: full decoder only")
    ap.add_argument("--check-blocks", type=int, default=20_000,
                    help="blocks on which the first pass is checked against the full decoder")
    ap.add_argument("--extend", action="store_true",
                    help="keep the table's points that reached --min-errors; go on from there")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=cfg.seed)
    ap.add_argument("--out", default=str(TABLE))
    a = ap.parse_args()
    import sionna
    import torch

    if a.threads:
        torch.set_num_threads(a.threads)
    old, old_meta = {}, {}
    try:
        old_meta = json.loads(open(a.out).read())
        old = {(e["mcs"], e["code_rate"], e["k"]): e for e in old_meta["entries"]}
    except (OSError, ValueError, KeyError):
        pass
    for item in a.mcs.split(","):
        mcs, rate = parse_mcs(item)
        e = run_mcs(item, a.k, a, old.get((mcs, rate, a.k)))
        old[(e["mcs"], e["code_rate"], e["k"])] = e
        write_json(a.out, {"sionna_version": sionna.__version__, "torch_version":
                           torch.__version__, "channel": "AWGN, Es/N0",
                           "decoder": {"cn_update": "boxplus-phi", "num_iter": a.iterations,
                                       "schedule": "flooding", "demapping": "app"},
                           "max_blocks": max(a.max_blocks, old_meta.get("max_blocks", 0)),
                           "min_errors": a.min_errors,
                           # every run that wrote into this table, oldest first
                           "runs": old_meta.get("runs", []) + [" ".join(sys.argv[1:])],
                           "seed": a.seed, "entries": list(old.values())})


if __name__ == "__main__":
    main()
