"""``xhap codec run``: code a trace or a dataset's reported sessions, with or without loss."""

from __future__ import annotations

from pathlib import Path

from ..errors import XhapError, warn
from .common import add_config_arg, add_json_arg, add_world_arg, config_from, emit, finite


def register(sub) -> None:
    c = sub.add_parser("codec", help="perceptually coded streams (deadband, predictive)")
    csub = c.add_subparsers(dest="codec_cmd", required=True, metavar="{run}")
    p = csub.add_parser("run", help="packets, rate and perceptual error of a coded stream")
    p.add_argument("path", nargs="?", default=None, metavar="TRACE_OR_DATASET",
                   help="a trace file, or a dataset folder / dataset.toml (its reported "
                        "sessions); default: the built-in world's")
    p.add_argument("--model", choices=["deadband", "predictive"], default=None,
                   help="the codec (codec.model; default deadband)")
    p.add_argument("--predictor", metavar="NAME",
                   help="predictive coding's predictor (codec.predictor; default ridge)")
    p.add_argument("--restorer", metavar="NAME",
                   help="what the receiver displays once it knows of a loss (default: the "
                        "hold for deadband, the predictor for predictive)")
    p.add_argument("--k", type=finite("--k", 0.0, 10.0), help="Weber fraction (codec.k)")
    p.add_argument("--snr-db", type=finite("--snr-db", -50.0, 100.0),
                   help="losses from the link (link.loss.model) at this mean SNR; default none")
    p.add_argument("--samples", type=int, default=0,
                   help="code the first N samples of each session (0, default: all)")
    p.add_argument("--weights-dir", metavar="DIR", help="weights from DIR (xhap train --out)")
    p.add_argument("--backend", default="auto",
                   help="inference backend of the predictor and restorer: auto (default: "
                        "the first that works here, xhap on the native C kernel where a "
                        "compiler is), torch, onnx, native, numpy")
    add_world_arg(p)
    add_config_arg(p)
    add_json_arg(p)
    p.set_defaults(func=run_codec_cmd)


def run_codec_cmd(args) -> int:
    from ..codec import receivers, run_codec
    from ..estimators.loading import weights_path
    from ..realtime.backends import on_backend

    if args.samples < 0:
        raise XhapError(f"--samples must be >= 0, got {args.samples}")
    over = {"codec.k": args.k, "data.world": args.world}
    cfg = config_from(args, **over)
    model = args.model or (cfg.codec.model if cfg.codec.model != "none" else "deadband")
    # the receivers' names, weights and windows are checked before any data is loaded
    def opener(est, name):
        return on_backend(est, name, args.backend, weights_path(name, args.weights_dir)[0],
                          cfg.data.world)

    receivers(cfg, model, args.predictor, args.restorer, args.weights_dir, opener=opener)
    ds = None
    if args.path and Path(args.path).is_file() and not args.path.endswith(".toml"):
        from ..traces.loaders import Bounds, load_any

        traces = [load_any(args.path, bounds=Bounds.of(cfg.data))]
    else:
        from ..datasets import open_dataset

        if args.path:
            cfg = cfg.replace(**{"data.source": str(Path(args.path).expanduser().resolve())})
        ds = open_dataset(cfg)
        traces = ds.split.test
    res = run_codec(traces, cfg, model, args.predictor, args.restorer, snr_db=args.snr_db,
                    samples=args.samples, weights_dir=args.weights_dir, ds=ds, opener=opener)
    for w in res.pop("warnings"):
        warn(w)
    p = res["pooled"]
    out = {"model": res["model"], "predictor": res["predictor"], "backend": args.backend,
           "k": res["k"],
           "snr_db": res["snr_db"], "packets": p["packets"], "samples": p["samples"],
           "rate_hz": p["rate_hz"], "reduction": p["reduction"],
           "perceptual_error": p["perceptual_error"], "restoration_005": p["restoration_005"],
           "outage_ms_p99": p["outage_ms_p99"], "lost": p["lost"], "detected": p["detected"],
           "per_activity": res["per_activity"]}
    emit(args, out, [(k, v) for k, v in out.items() if k != "per_activity"])
    return 0
