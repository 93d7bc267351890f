"""``xhap reproduce`` (the main job) and ``xhap experiment NAME`` (one experiment)."""

from __future__ import annotations

from .common import (
    add_config_arg,
    add_data_arg,
    add_device_arg,
    add_no_cache_arg,
    config_from,
    data_override,
)


def _common(p) -> None:
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out)")
    p.add_argument("--quick", action="store_true", help="small version (<= 2 minutes)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the sweep points on a Dask distributed cluster")
    p.add_argument("--weights-dir", metavar="DIR",
                   help="weights from DIR (xhap train --out DIR); with --data and no "
                        "--weights-dir every learned model is trained first, into OUT/weights")
    add_data_arg(p)
    add_config_arg(p)
    add_device_arg(p)
    add_no_cache_arg(p)
    p.add_argument("--force", action="store_true",
                   help="replace --out even when it holds files that are not an xhap run")
    p.add_argument("--codec", choices=["none", "deadband", "predictive"], default=None,
                   help="the coded-stream experiment studies this codec only (codec.model; "
                        "default none: both; plain deadband stays as the reference)")


def _command() -> str:
    import shlex
    import sys

    return shlex.join(["xhap", *sys.argv[1:]])


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="every table and figure of the paper -> report.html")
    _common(p)
    p.set_defaults(func=run_reproduce)
    p = sub.add_parser("experiment", help="run one experiment (CSV/JSON and PNG in --out)")
    p.add_argument("name", help="the experiment (models, min-snr, ...; a wrong name lists them)")
    _common(p)
    p.set_defaults(func=run_experiment)


def run_reproduce(args) -> int:
    from ..reproduce import run_all

    run_all(config_from(args, **data_override(args), **{"codec.model": args.codec}), args.out,
            args.quick, args.scheduler, args.weights_dir, force=args.force, command=_command())
    return 0


def run_experiment(args) -> int:
    from ..reproduce import run_all

    run_all(config_from(args, **data_override(args), **{"codec.model": args.codec}), args.out,
            args.quick, args.scheduler, args.weights_dir, {args.name}, force=args.force,
            command=_command())
    return 0
