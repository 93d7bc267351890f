"""``xhap export`` and ``xhap bench latency``."""

from __future__ import annotations

import os
import sys

from ..errors import XhapError, warn
from ..outputs import check_file
from .common import add_json_arg, emit, finite, positive_int


def register(sub) -> None:
    p = sub.add_parser("export", help="export a receiver: ONNX, or a libxhap bundle (C)")
    p.add_argument("--model", required=True)
    p.add_argument("--format", choices=["onnx", "c"], default="onnx",
                   help="onnx: FILE.onnx for ONNX Runtime (learned models); c: DIR/NAME.bundle "
                        "for libxhap (zoh, linear, ridge, kalman, xhap; docs/libxhap.md)")
    p.add_argument("--out", required=True, metavar="FILE|DIR",
                   help="onnx: FILE.onnx, its manifest FILE.json beside it; c: the folder")
    p.add_argument("--window", type=positive_int("--window"),
                   help="c: the window of a receiver that takes any (zoh, linear; default 20); "
                        "a trained one has its own")
    p.add_argument("--parents", action="store_true", help="create missing folders of --out")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--weights", metavar="FILE", help="weights instead of the shipped ones")
    p.set_defaults(func=run_export)

    b = sub.add_parser("bench", help="benchmarks")
    bsub = b.add_subparsers(dest="bench_cmd", required=True, metavar="{latency}")
    p = bsub.add_parser("latency", help="single-step latency, batch 1, one thread")
    p.add_argument("--models", help="comma-separated names (default: every registered one)")
    p.add_argument("--backends", default="torch,onnx,native",
                   help="comma-separated: torch, onnx, native, c (libxhap, timed in C by "
                        "xhap-replay); default torch,onnx,native")
    p.add_argument("--calls", type=positive_int("--calls"), default=10_000,
                   help="timed calls per model and backend, at most (default 10000; c: "
                        "rounded up to whole passes of 1,497, at most 200 passes)")
    p.add_argument("--budget-s", type=finite("--budget-s", 0.0), default=1.5, metavar="S",
                   help="stop timing an entry after S seconds once 2000 calls are in (0: "
                        "always --calls; default 1.5)")
    p.add_argument("--warmup", type=positive_int("--warmup", allow_zero=True), default=300,
                   help="untimed calls before each entry (default 300)")
    p.add_argument("--cpu", type=int, metavar="N",
                   help="pin this process to CPU core N first (a quieter core)")
    add_json_arg(p)
    p.set_defaults(func=run_latency)


def run_export(args) -> int:
    import json
    from pathlib import Path

    from ..realtime.onnx_backend import export_onnx

    out = Path(args.out)
    if args.format == "c":
        return _export_bundle(args, out)
    if args.window is not None:
        raise XhapError("--window is for --format c (an ONNX export has the model's window)")
    if out.suffix != ".onnx":
        raise XhapError(f"--out must end in .onnx, got {args.out!r}")
    if not out.parent.is_dir() and not args.parents:
        raise XhapError(f"{out.parent}: no such folder (--parents creates it)")
    if out.parent.is_dir():
        check_file(out, inputs=[args.weights], force=args.force)
    man = out.with_suffix(".json")
    if man.exists():
        try:
            mine = "opset" in json.loads(man.read_text())
        except (OSError, ValueError):
            mine = False
        if not mine:
            raise XhapError(f"{man}: exists and is not an ONNX export manifest (it would be "
                            f"overwritten); choose another --out")
    print(export_onnx(args.model, out, args.weights))
    return 0


def _export_bundle(args, folder) -> int:
    from pathlib import Path

    from .. import handover
    from ..estimators import get, resolve
    from ..estimators.spec import shipped_path
    from ..io import atomic_path
    from ..realtime.bundle import MODELS, encode, from_receiver

    name = resolve([args.model], "--model")[0]
    if name not in MODELS:
        raise XhapError(f"libxhap runs {', '.join(MODELS)}, not {name!r} (export it with "
                        f"--format onnx)")
    if folder.exists() and not folder.is_dir() or not (folder.is_dir() or args.parents):
        raise XhapError(f"--out {folder}: no such folder (--parents creates it)")
    est = get(name).load(args.weights)                 # every input checked before a write
    # the hand-over chosen on its selection split travels in the bundle
    wdir = Path(args.weights).parent if args.weights else shipped_path(name, None).parent
    ho, why = handover.resolve("auto", 0, est, name, wdir)
    if why:
        warn(why)
    handover.attach(est, ho)
    own = getattr(est, "window", None)
    if own and args.window not in (None, own):
        raise XhapError(f"{name} was trained with window {own}; --window is for receivers "
                        f"that take any (zoh, linear)")
    raw = encode(from_receiver(est, args.window))
    if folder.is_dir():
        check_file(folder / f"{name}.bundle", inputs=[args.weights], force=args.force)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{name}.bundle"
    with atomic_path(out, suffix=".bundle") as tmp:
        Path(tmp).write_bytes(raw)
    print(out)
    return 0


MAX_CALLS = 10_000_000     # 80 MB of timings per entry


def run_latency(args) -> int:
    from ..estimators import resolve
    from ..realtime.backends import BACKENDS
    from ..realtime.latency import bench_all

    if args.models is not None and not args.models.replace(",", "").strip():
        raise XhapError("--models names no model")
    models = resolve(args.models.split(",") if args.models is not None else None, "--models")
    backends = [b for b in args.backends.split(",") if b]
    for b in backends:
        if b not in (*BACKENDS, "c"):
            raise XhapError(f"unknown backend {b!r} (known: {', '.join(BACKENDS)}, c)")
    if args.cpu is not None:
        try:
            os.sched_setaffinity(0, {args.cpu})
        except (OSError, ValueError, AttributeError) as exc:
            raise XhapError(f"--cpu {args.cpu}: cannot pin to that core ({exc})") from None
    if args.calls > MAX_CALLS:
        raise XhapError(f"--calls {args.calls} is more than {MAX_CALLS:,} (each call's time is "
                        f"kept in memory; --budget-s bounds the time instead)")
    from ..resources import require_memory

    # each call's time and, for a split forward, its prepare's: float64 each, one entry at a time
    need = 16 * args.calls
    if "c" in backends:              # the replay program's timings of every tick of its passes
        from ..realtime.latency_c import BYTES_PER_CALL, LOST_PER_PASS, passes

        need = max(need, BYTES_PER_CALL * passes(args.calls) * LOST_PER_PASS)
    require_memory(need, f"--calls {args.calls:,}", "ask for fewer calls")
    skipped: dict = {}
    res = bench_all(models, backends, args.calls, skipped=skipped,
                    budget_s=args.budget_s or None, warmup=args.warmup)
    for k, why in skipped.items():
        print(f"note: {k} left out: {why}", file=sys.stderr)
    if args.json:
        emit(args, res)
    else:
        print(f"{'model/backend':<22} {'p50 us':>8} {'p99 us':>8} {'p99.9 us':>9}")
        for k, v in res.items():
            print(f"{k:<22} {v['p50_us']:>8.1f} {v['p99_us']:>8.1f} {v['p999_us']:>9.1f}")
            if "prepare_p50_us" in v:
                print(f"{'  (its prepare)':<22} {v['prepare_p50_us']:>8.1f} "
                      f"{v['prepare_p99_us']:>8.1f} {v['prepare_p999_us']:>9.1f}")
    return 0
