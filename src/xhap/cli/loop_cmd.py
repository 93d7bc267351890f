"""``xhap loop run``: one session of a world closed over the lossy link (docs/loop.md)."""

from __future__ import annotations

from ..activities import ACTIVITIES
from ..errors import XhapError, warn
from ..io import write_with
from ..outputs import check_file
from .common import add_config_arg, add_json_arg, add_world_arg, config_from, emit, finite


def register(sub) -> None:
    lp = sub.add_parser("loop", help="the teleoperation loop closed over the lossy link")
    lsub = lp.add_subparsers(dest="loop_cmd", required=True, metavar="{run}")
    p = lsub.add_parser("run", help="one session in the loop, beside the lossless loop")
    add_world_arg(p)
    p.add_argument("--activity", default="dyn_push", help="default dyn_push")
    p.add_argument("--repetition", type=int, default=None,
                   help="default: the first reported repetition (data.test_repetitions)")
    p.add_argument("--seed", type=int, help="the root seed (seed): the session and the draws")
    p.add_argument("--duration-s", type=finite("--duration-s", 1.0, 3600.0),
                   help="the session's length (data.duration_s; default 120)")
    p.add_argument("--model", default="ridge",
                   help="the operator's receiver on the force stream (default ridge)")
    p.add_argument("--weights-dir", metavar="DIR", help="weights from DIR (xhap train --out)")
    p.add_argument("--backend", default="auto",
                   help="the receiver's inference backend: auto (default: xhap on the native "
                        "C kernel where a compiler is), torch, onnx, native, numpy")
    p.add_argument("--snr-db", type=finite("--snr-db", -50.0, 100.0),
                   help="mean SNR of the snr loss model (each direction its own draws)")
    p.add_argument("--loss", metavar="MODEL",
                   help="a registered loss model (link.loss.model): none, snr (default with "
                        "--snr-db), gilbert-elliott, trace")
    p.add_argument("--delay-ms", type=finite("--delay-ms", 1.0, 1000.0),
                   help="one-way delay of each direction (default: the world's)")
    p.add_argument("--passivity", metavar="NAME",
                   help="a registered passivity controller on both ports (loop.passivity: "
                        "none, tdpa; docs/loop.md); the lossless loop runs under the same "
                        "control")
    p.add_argument("--command", metavar="NAME",
                   help="what the far side acts on while commands are lost (loop.command: "
                        "hold, extrapolate)")
    p.add_argument("--codec", choices=["none", "deadband", "predictive"],
                   help="the force stream: a packet per tick, or deadband- or predictive-coded "
                        "(loop.codec; predictive with codec.predictor)")
    p.add_argument("--ack", action="store_true", default=None,
                   help="commands acknowledge the coded stream; the far side resends a lost "
                        "update (loop.ack)")
    p.add_argument("--out", metavar="FILE.npz", help="the per-tick arrays (docs/loop.md)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_config_arg(p)
    add_json_arg(p)
    p.set_defaults(func=run_loop_cmd)


def run_loop_cmd(args) -> int:
    cfg = config_from(args, **{"seed": args.seed, "data.world": args.world,
                               "data.duration_s": args.duration_s,
                               "loop.passivity": args.passivity, "loop.command": args.command,
                               "loop.codec": args.codec, "loop.ack": args.ack,
                               "loop.delay_ms": args.delay_ms})
    if args.activity not in ACTIVITIES:
        raise XhapError(f"unknown activity {args.activity!r} (known: {', '.join(ACTIVITIES)})")
    rep = args.repetition if args.repetition is not None else (
        cfg.data.test_repetitions or cfg.data.val_repetitions or (0,))[0]
    if not 0 <= rep < 10_000:
        raise XhapError(f"--repetition must be in 0..9999, got {rep}")
    loss_name = args.loss or ("snr" if args.snr_db is not None else "none")
    if loss_name == "snr" and args.snr_db is None:
        raise XhapError("--loss snr needs --snr-db")
    if args.out:
        check_file(args.out, inputs=[args.config], force=args.force)
        if not args.out.endswith(".npz"):
            raise XhapError(f"--out {args.out}: the arrays are written as .npz")
    from ..estimators import get, window_of
    from ..link.loss import loss_model
    from ..loop import COMMANDS, PASSIVITY, compare, load_receiver, run_loop

    get(args.model)                                  # a known receiver, before any work
    PASSIVITY.get(cfg.loop.passivity), COMMANDS.get(cfg.loop.command)
    if cfg.loop.ack and cfg.loop.codec == "none":
        raise XhapError("--ack acknowledges the coded stream: it needs --codec deadband or "
                        "predictive")
    loss = None
    if loss_name != "none":
        cfg = cfg.replace(**{"link.loss.model": loss_name})
        loss = loss_model(cfg.link)
    ho = (cfg.restoration.handover, cfg.restoration.handover_blend)
    est, notes = load_receiver(args.model, args.weights_dir, cfg.data.world, args.backend, *ho)
    for n in notes:
        warn(n)
    window = window_of(est, cfg.data.window)
    pred = None
    if cfg.loop.codec == "predictive":        # the same weights folder and backend
        pred, more = load_receiver(cfg.codec.predictor, args.weights_dir, cfg.data.world,
                                   args.backend, *ho)
        for n in more:
            warn(n)
    ref = run_loop(cfg, args.activity, rep, None, window, lossless=True, predictor=pred)
    run = run_loop(cfg, args.activity, rep, est, window, loss, args.snr_db, predictor=pred)
    lc = cfg.loop
    res = {"world": cfg.data.world, "activity": args.activity, "repetition": rep,
           "model": args.model, "backend": getattr(est, "backend", args.backend),
           "loss": loss_name, "snr_db": args.snr_db,
           "passivity": lc.passivity, "command": lc.command, "codec": lc.codec, "ack": lc.ack,
           "delay_ms": run.delay * 1e3 * float(run.t[1] - run.t[0]),
           **compare(run, ref, cfg.codec.k_jnd, cfg.codec.a_n)}
    if args.out:
        import numpy as np

        write_with(args.out, lambda tmp: np.savez_compressed(tmp, **run.arrays()), ".npz")
    rows = [(k, v) for k, v in res.items() if not isinstance(v, dict)]
    for group in ("energy", "transparency", "packets"):
        rows += [(f"{group}.{k}", v) for k, v in res[group].items()]
    rows += [(f"task.{k}", v) for k, v in res["task"].items()]
    rows += [(f"lossless.{g}.{k}", v) for g in ("energy", "transparency")
             for k, v in res["lossless"][g].items()]
    emit(args, res, rows)
    return 0
