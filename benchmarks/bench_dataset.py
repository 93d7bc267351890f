"""Loading a user dataset: 15 Kinaesthetic pairs x 120 s (two 120,000-row CSVs each, about
300 MB of text), cold (parse, align, resample, cache) and warm (from the prepared-array cache).

    python benchmarks/bench_dataset.py [--sessions 15] [--keep DIR]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from xhap.config import Config
from xhap.datasets import open_dataset
from xhap.traces.dataset import default_dataset
from xhap.traces.export import write_kinaesthetic
from xhap.traces.tables import read_table, read_table_strict


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sessions", type=int, default=15)
    ap.add_argument("--keep", metavar="DIR", help="write the dataset here and keep it")
    a = ap.parse_args()
    root = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="xhap-bench-ds-"))
    cache = Path(tempfile.mkdtemp(prefix="xhap-bench-cache-"))
    try:
        traces = default_dataset(Config())[: a.sessions]
        t = time.perf_counter()
        for i, tr in enumerate(traces):
            write_kinaesthetic(tr, root / tr.activity, f"rep{i % 3}", 1.5 + 0.1 * i, 2)
        size = sum(p.stat().st_size for p in root.rglob("*.csv")) / 2 ** 20
        print(f"wrote {len(traces)} pairs ({size:.0f} MB of CSV) in "
              f"{time.perf_counter() - t:.1f} s")
        cfg = Config().replace(**{"data.source": str(root), "data.cache_dir": str(cache)})
        t = time.perf_counter()
        ds = open_dataset(cfg)
        cold = time.perf_counter() - t
        t = time.perf_counter()
        again = open_dataset(cfg)
        warm = time.perf_counter() - t
        print(f"cold load: {cold:.1f} s ({len(ds.entries)} sessions, "
              f"{sum(len(x) for x in ds.traces):,} samples)")
        print(f"warm load: {warm:.2f} s ({again.cached} of {len(again.entries)} from the cache)")
        one = next(root.rglob("*Client.csv"))
        for name, reader in (("pyarrow fast path", read_table),
                             ("strict reader", read_table_strict)):
            t = time.perf_counter()
            rows = reader(one)[1].shape[0]
            print(f"{name}: one {rows:,}-row CSV in {time.perf_counter() - t:.2f} s")
    finally:
        shutil.rmtree(cache, ignore_errors=True)
        if not a.keep:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
