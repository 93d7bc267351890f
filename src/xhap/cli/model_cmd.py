"""``xhap models``, ``xhap train`` and ``xhap evaluate``."""

from __future__ import annotations

from pathlib import Path

from ..errors import XhapError
from .common import add_config_arg, add_json_arg, config_from, emit, positive_int


def register(sub) -> None:
    p = sub.add_parser("models", help="list the estimators and their parameter counts")
    add_json_arg(p)
    p.set_defaults(func=run_models)

    p = sub.add_parser("train", help="train an estimator on the default dataset")
    p.add_argument("--model", required=True)
    p.add_argument("--epochs", type=positive_int("--epochs"))
    p.add_argument("--out", default="runs", metavar="DIR",
                   help="checkpoints go to DIR/MODEL (default: runs)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/MODEL/last")
    p.add_argument("--tensorboard", action="store_true", help="log to DIR/MODEL/tb")
    add_config_arg(p)
    p.set_defaults(func=run_train)

    p = sub.add_parser("evaluate", help="Table II metrics on the validation split")
    p.add_argument("--models", default="xhap,tcn,convlstmtran,zoh,linear,ridge",
                   help="comma-separated names (default: all)")
    p.add_argument("--weights-dir", metavar="DIR",
                   help="read NAME.safetensors from DIR instead of the shipped weights")
    p.add_argument("--stride", type=positive_int("--stride"), default=10,
                   help="evaluate every STRIDE-th validation window (default 10)")
    p.add_argument("--out", metavar="DIR", help="also write evaluate.json and table.csv")
    p.add_argument("--latency-calls", type=positive_int("--latency-calls"), default=2000)
    add_json_arg(p)
    add_config_arg(p)
    p.set_defaults(func=run_evaluate)


def run_models(args) -> int:
    from ..estimators import list_models

    rows = list_models()
    if args.json:
        emit(args, [{"name": r["name"], "params": r["params"], "kind": r["kind"]} for r in rows])
    else:
        for r in rows:
            print(f"{r['name']:<14} {r['params']:>9,}  {r['kind']:<8} {r['description']}")
    return 0


def run_train(args) -> int:
    from ..estimators import SPECS, save_ridge
    from ..evaluation import default_split
    from ..training import fit_ridge, train

    if args.model not in SPECS:
        raise XhapError(f"unknown model {args.model!r} (known: {', '.join(SPECS)})")
    cfg = config_from(args)
    if SPECS[args.model].kind == "fixed":
        raise XhapError(f"model {args.model!r} has nothing to train")
    split = default_split(cfg, print)
    out = Path(args.out) / args.model
    if args.model == "ridge":
        est = fit_ridge(split, cfg)
        print(save_ridge(out / "ridge.safetensors", est, {"seed": cfg.seed}))
        return 0
    r = train(args.model, split, cfg, out, epochs=args.epochs, resume=args.resume,
              tensorboard=args.tensorboard)
    print(f"best epoch {r.best_epoch + 1}: val MSE {r.best_val_mse:.4e} N^2; "
          f"checkpoints in {out}")
    return 0


def run_evaluate(args) -> int:
    from ..estimators import SPECS, load
    from ..evaluation import default_split, evaluate, latency, windows_of
    from ..io import write_csv, write_json
    from ..metrics import TABLE_KEYS

    names = [n.strip() for n in args.models.split(",") if n.strip()]
    for n in names:
        if n not in SPECS:
            raise XhapError(f"unknown model {n!r} (known: {', '.join(SPECS)})")
    ests = {}
    for n in names:
        path = Path(args.weights_dir) / f"{n}.safetensors" if args.weights_dir else None
        ests[n] = load(n, path)
    cfg = config_from(args)
    split = default_split(cfg)
    L = cfg.data.window
    for n, e in ests.items():
        w = getattr(e, "window", L)
        if w != L:
            raise XhapError(f"model {n!r} was trained with window {w}, data.window is {L}")
    val = windows_of(split.val, L, stride=args.stride)
    out = {}
    for n, e in ests.items():
        m = evaluate(e, val)
        m.update({k: v for k, v in latency(e, L, calls=args.latency_calls).items()
                  if k != "latency_p999_us"})
        out[n] = m
    if args.out:
        d = Path(args.out)
        write_json(d / "evaluate.json", out)
        write_csv(d / "table.csv", ["model", *TABLE_KEYS, "params", "latency_p50_us"],
                  [[n, *(m[k] for k in TABLE_KEYS), m["params"], m["latency_p50_us"]]
                   for n, m in out.items()])
    if args.json:
        emit(args, out)
    else:
        print(f"{'model':<13} {'MSE (N^2)':>10} {'@0.05N':>7} {'@0.1N':>7} {'rel10%':>7} "
              f"{'rel20%':>7} {'params':>9} {'p50 us':>8} {'p99 us':>8}")
        for n, m in out.items():
            print(f"{n:<13} {m['mse']:>10.3e} {m['restoration_005']:>7.1%} "
                  f"{m['restoration_01']:>7.1%} {m['rel_restoration_10']:>7.1%} "
                  f"{m['rel_restoration_20']:>7.1%} {m['params']:>9,} "
                  f"{m['latency_p50_us']:>8.0f} {m['latency_p99_us']:>8.0f}")
    return 0
