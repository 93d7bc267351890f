"""``xhap models``, ``xhap train`` and ``xhap evaluate``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import BASES, OUTPUTS, RECIPES
from ..errors import XhapError
from .common import (
    add_config_arg,
    add_data_arg,
    add_device_arg,
    add_json_arg,
    add_no_cache_arg,
    config_from,
    data_override,
    emit,
    finite,
    positive_int,
    warn,
)


def register(sub) -> None:
    p = sub.add_parser("models", help="list the estimators and their parameter counts")
    add_json_arg(p)
    p.set_defaults(func=run_models)

    p = sub.add_parser("train", help="train (or fit) estimators into a weights folder")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--model", help="a learned or fitted model (xhap models)")
    g.add_argument("--all", action="store_true", help="every learned model, and fit ridge")
    p.add_argument("--epochs", type=positive_int("--epochs"))
    p.add_argument("--budget-min", type=finite("--budget-min"),
                   help="cap each model's training at this many minutes (train.budget_min)")
    p.add_argument("--out", default="runs", metavar="DIR",
                   help="weights go to DIR/MODEL.safetensors, checkpoints to DIR/MODEL/ "
                        "(default: runs); read them back with --weights-dir DIR")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted (DIR/MODEL.partial) or ended (DIR/MODEL) "
                        "training from its last checkpoint")
    p.add_argument("--force", action="store_true",
                   help="replace a model trained into DIR before (or an interrupted training)")
    p.add_argument("--tensorboard", action="store_true", help="log to DIR/MODEL/tb")
    p.add_argument("--workers", type=positive_int("--workers", allow_zero=True), default=1,
                   help="train the models of --all side by side in N local processes (0: one "
                        "per core; default 1: one after the other in this process)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="train them on a Dask distributed cluster (the workers must see the "
                        "dataset at the same path)")
    p.add_argument("--recipe", choices=sorted(RECIPES),
                   help="training recipe (train.recipe; default tuned, docs/estimators.md)")
    p.add_argument("--output", choices=OUTPUTS,
                   help="what a learned model predicts: the absolute force (paper) or the "
                        "change from the last one (train.output; default delta)")
    p.add_argument("--base", choices=BASES,
                   help="the receiver a delta output is added to (train.base; default auto: "
                        "the better of ridge and zoh on the selection split)")
    add_data_arg(p)
    add_config_arg(p)
    add_device_arg(p)
    p.set_defaults(func=run_train)

    p = sub.add_parser("evaluate", help="Table II metrics on the test split")
    p.add_argument("--models", help="comma-separated names (default: every registered one)")
    p.add_argument("--weights-dir", metavar="DIR",
                   help="read NAME.safetensors from DIR instead of the shipped weights")
    p.add_argument("--stride", type=positive_int("--stride"), default=10,
                   help="evaluate every STRIDE-th validation window (default 10)")
    p.add_argument("--out", metavar="DIR", help="also write evaluate.json and table.csv")
    p.add_argument("--force", action="store_true",
                   help="replace --out even when it holds files that are not an xhap run")
    p.add_argument("--latency-calls", type=positive_int("--latency-calls"), default=500,
                   help="batch-1 calls per model for the latency columns (default 500; "
                        "xhap bench latency measures them properly)")
    p.add_argument("--horizon-stride", type=int, default=100, metavar="N",
                   help="bursts of 50 losses from every N-th test window for the error against "
                        "the steps since the last packet (0: skip)")
    p.add_argument("--codec", choices=["none", "deadband", "predictive"], default=None,
                   help="also code the test sessions (codec.model; docs/codec.md) with each "
                        "model as the predictor (predictive) or the restorer (deadband, under "
                        "loss at codec.snr_db): its packets/s and perceptual error")
    p.add_argument("--data", action="append", metavar="PATH",
                   help="a dataset folder or dataset.toml (default: data.source, else the "
                        "built-in simulated dataset; docs/data.md); repeat it to evaluate "
                        "several datasets in one run")
    p.add_argument("--world", metavar="NAME[,NAME]",
                   help="the built-in world(s): virtual, robot, or virtual,robot for both "
                        "(data.world; default virtual)")
    p.add_argument("--workers", type=positive_int("--workers", allow_zero=True),
                   help="score the receivers' parts in N local processes (executor.workers; "
                        "0: one per core; default 1: in this process); the numbers of a "
                        "one-thread serial run (docs/benchmarks.md, 'Scale-out')")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="score them on a Dask cluster (executor.scheduler; the workers must "
                        "see the datasets and weights at the same paths)")
    add_no_cache_arg(p)
    add_json_arg(p)
    add_config_arg(p)
    add_device_arg(p)
    p.set_defaults(func=run_evaluate)


def run_models(args) -> int:
    from ..estimators import list_models

    rows = list_models()
    if args.json:
        emit(args, [{k: r[k] for k in ("name", "params", "kind", "backends")} for r in rows])
    else:
        for r in rows:
            print(f"{r['name']:<14} {r['params']:>9,}  {r['kind']:<8} "
                  f"{','.join(r['backends']):<18} {r['description']}")
    return 0


def run_train(args) -> int:
    from ..datasets import open_dataset
    from ..training import train_into, trainable
    from ..training.workflow import check_out, fixed_handovers, train_all

    if args.budget_min is not None and args.budget_min <= 0:
        raise XhapError(f"--budget-min must be positive, got {args.budget_min:g}")
    names = trainable(None if args.all else [args.model])
    cfg = config_from(args, **data_override(args), **{"train.budget_min": args.budget_min,
                                                      "train.recipe": args.recipe,
                                                      "train.output": args.output,
                                                      "train.base": args.base})
    check_out(args.out, names, args.force, args.resume)    # before the dataset is opened
    ds = open_dataset(cfg, progress=print)
    print(f"dataset: {ds.describe()}")
    if args.workers != 1 or args.scheduler:
        if args.tensorboard:
            raise XhapError("--tensorboard logs one model at a time: use it without "
                            "--workers / --scheduler")
        paths = train_all(names, cfg, args.out, args.epochs, args.resume, args.workers,
                          args.scheduler, force=args.force)
        for n, path in zip(names, paths):
            print(f"{n}: {path}")
    else:
        for n in names:
            path = train_into(n, ds, cfg, args.out, epochs=args.epochs, resume=args.resume,
                              tensorboard=args.tensorboard, force=args.force)
            print(f"{n}: {path}")
    # the receivers without weights get their hand-over on the same selection split
    print(f"hand-over of the receivers without weights: {fixed_handovers(ds, cfg, args.out)}")
    return 0


def _evaluate_configs(args) -> list:
    """One config per dataset to evaluate: each ``--data``, else each ``--world`` (a comma
    list), else the configured dataset; several of both are refused (which with which?)."""
    datas = args.data or []
    worlds = [w.strip() for w in (args.world or "").split(",") if w.strip()]
    for w in worlds:
        if w not in ("virtual", "robot"):
            raise XhapError(f"--world {w!r}: choose virtual or robot")
    if len(datas) > 1 and len(worlds) > 1:
        raise XhapError("several --data and several --world: give several of one of them")
    over = {"codec.model": args.codec, "executor.workers": args.workers,
            "executor.scheduler": args.scheduler}
    return [config_from(args, **data_override(argparse.Namespace(data=d, world=w)), **over)
            for d in datas or [None] for w in worlds or [None]]


def run_evaluate(args) -> int:
    from ..estimators import get, resolve
    from ..estimators.loading import weights_path
    from ..evaluation import selection_verdict
    from ..experiments.scoring import Scoring, score_datasets
    from ..io import write_csv, write_json
    from ..metrics import TABLE_KEYS
    from ..outputs import check_run_folder, run_folder, seal

    if args.models is not None and not args.models.replace(",", "").strip():
        raise XhapError("--models names no model")
    names = resolve(args.models.split(",") if args.models is not None else None, "--models")
    cfgs = _evaluate_configs(args)
    if args.out:
        check_run_folder(args.out, args.force)     # refused before the work, not after it
    for name in names:      # every weights file opened before any data is loaded
        path, _ = weights_path(name, args.weights_dir)
        for world in sorted({c.data.world for c in cfgs} if get(name).has_weights else ()):
            get(name).load(path, world)
    s = Scoring(args.stride, args.horizon_stride, args.latency_calls)
    ex = cfgs[0].executor
    runs = score_datasets(cfgs, names, args.weights_dir, s, ex.workers, ex.scheduler or None,
                          warn=warn)
    outs = []
    for cfg, r in zip(cfgs, runs):
        if cfg.codec.model != "none":
            _codec_columns(r.models, cfg, r.ds, args.weights_dir)
        # the verdict on the selection sessions, never on the reported ones
        best = selection_verdict(r.ests, r.ds.split, cfg.data.window)
        o = {"dataset": r.ds.name, "split": "test", "models": r.models, "best": best}
        if len(cfgs) > 1:      # the world picks the shipped weights, also for a user's data
            o = {"dataset": r.ds.name, "world": cfg.data.world, **o}
        outs.append(o)
    out = outs[0] if len(outs) == 1 else {"runs": outs}
    if args.out:
        cols = ["model", *TABLE_KEYS, "params", "window", "latency_p50_us"]
        lead = [] if len(outs) == 1 else ["dataset", "world"]
        with run_folder(Path(args.out), args.force) as d:    # complete or absent
            write_json(d / "evaluate.json", out)
            write_csv(d / "table.csv", lead + cols,
                      [[*([o["dataset"], o["world"]] if lead else []), n,
                        *(m[k] for k in TABLE_KEYS), m["params"], m["window"],
                        m["latency_p50_us"]]
                       for o in outs for n, m in o["models"].items()])
            seal(d, {"command": "xhap evaluate", "dataset": ", ".join(o["dataset"]
                                                                       for o in outs)})
    if args.json:
        emit(args, out)
        return 0
    for cfg, o in zip(cfgs, outs):
        if len(outs) > 1:
            print(f"dataset: {o['dataset']} (world {o['world']}: its shipped weights)")
        _print_evaluation(o, cfg, args.horizon_stride)
    return 0


def _print_evaluation(o: dict, cfg, horizon_stride: int) -> None:
    models, best = o["models"], o["best"]
    print(f"{'model':<13} {'MSE (N^2)':>10} {'@0.05N':>7} {'@0.1N':>7} {'rel10%':>7} "
          f"{'rel20%':>7} {'params':>9} {'L':>4} {'p50 us':>8} {'p99 us':>8}")
    for n, m in models.items():
        print(f"{n:<13} {m['mse']:>10.3e} {m['restoration_005']:>7.1%} "
              f"{m['restoration_01']:>7.1%} {m['rel_restoration_10']:>7.1%} "
              f"{m['rel_restoration_20']:>7.1%} {m['params']:>9,} {m['window']:>4} "
              f"{m['latency_p50_us']:>8.0f} {m['latency_p99_us']:>8.0f}")
    if horizon_stride:
        h0 = next(iter(models.values()))["horizon"]["steps"]
        print("restored at 0.05 N after k steps without a packet, k = " + ", ".join(map(str, h0)))
        for n, m in models.items():
            print(f"  {n:<13} " + " ".join(f"{v:6.1%}" for v in m["horizon"]["restoration_005"]))
    if cfg.codec.model != "none":
        c0 = next(iter(models.values()))["codec"]
        how = ("as the predictor, no loss" if c0["model"] == "predictive" else
               f"restoring deadband under loss at {c0['snr_db']:g} dB")
        print(f"{c0['model']} coding, k = {c0['k']:g}, each model {how}: packets/s, "
              f"perceptual error")
        for n, m in models.items():
            print(f"  {n:<13} {m['codec']['rate_hz']:6.0f} {m['codec']['perceptual_error']:7.2%}")
    print(f"best receiver (restoration at 0.05 N, then MSE, {best['horizon']}, on the "
          f"{best['split']} split): {best['overall']}; per "
          f"activity: " + ", ".join(f"{a} {n}" for a, n in best["per_activity"].items()))
    if "best_learned" in best:
        verdict = "beats" if best["learned_beats_classical"] else "does not beat"
        print(f"best learned ({best['best_learned']}) {verdict} the best classical "
              f"({best['best_classical']}) by more than the sampling spread: "
              f"{100 * best['margin']:+.2f} points (spread {100 * best['spread']:.2f})")


def _codec_columns(models: dict, cfg, ds, weights_dir) -> None:
    """Each model's coded stream on the test sessions (``codec.samples`` of each):
    predictive coding with it as the predictor, without loss; or deadband coding under loss
    at ``codec.snr_db`` with it restoring once a loss is known."""
    from ..codec import run_codec

    c = cfg.codec
    for n, m in models.items():
        if c.model == "predictive":
            r = run_codec(ds.split.test, cfg, "predictive", n, "", weights_dir=weights_dir,
                          ds=ds)
        else:
            r = run_codec(ds.split.test, cfg, "deadband", None, n, snr_db=c.snr_db,
                          weights_dir=weights_dir, ds=ds)
        p = r["pooled"]
        m["codec"] = {"model": c.model, "k": c.k, "snr_db": r["snr_db"],
                      **{k: p[k] for k in ("rate_hz", "reduction", "perceptual_error",
                                           "outage_ms_p99", "lost", "detected")}}
