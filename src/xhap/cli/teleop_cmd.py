"""``xhap teleop serve | emulate | operator | demo``: teleoperation over UDP."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

from .. import handover
from ..errors import XhapError
from .common import (
    add_json_arg,
    add_world_arg,
    config_from,
    data_override,
    emit,
    finite,
    positive_int,
    warn,
)


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    try:
        n = int(port)
    except ValueError:
        raise XhapError(f"expected HOST:PORT, got {text!r}") from None
    if not 0 <= n <= 65535:
        raise XhapError(f"port {n} in {text!r} is outside 0-65535")
    return host or "127.0.0.1", n


def _resolve(text: str) -> tuple[str, int]:
    """HOST:PORT as the socket layer reports a source (an IPv4 address and a port)."""
    host, port = _addr(text)
    try:
        return socket.gethostbyname(host), port
    except OSError:
        raise XhapError(f"cannot resolve the host of {text!r}") from None


def _precheck(args) -> None:
    """Every argument that can be checked without data, before any is loaded or simulated:
    the addresses, the model's name, its backend, its weights folder, the C backend's models
    and its raw stream."""
    for name in ("to", "listen", "peer"):
        if getattr(args, name, None):
            _addr(getattr(args, name))
    peer = config_from(args).teleop.peer
    if peer:
        _addr(peer)
    if getattr(args, "backend", "auto") == "c" and hasattr(args, "codec") and config_from(
            args, **{"codec.model": args.codec}).codec.model != "none":
        raise XhapError("--backend c runs the raw stream's operator; the coded demo's "
                        "operator is the Python one (its decoder in C: docs/libxhap.md)")
    model = getattr(args, "model", None)
    if not model or model == "best":
        return
    from ..estimators.loading import weights_path

    _runs_on(model, getattr(args, "backend", "auto"))
    weights_path(model, getattr(args, "weights_dir", None))


def _runs_on(model: str, backend: str) -> None:
    """A known model on a backend it has (``c``: libxhap's models)."""
    from ..estimators import get
    from ..realtime.backends import resolve
    from ..realtime.bundle import MODELS

    if backend != "c":
        resolve(model, backend)
    elif get(model) and model not in MODELS:
        raise XhapError(f"libxhap runs {', '.join(MODELS)}, not {model!r}")


def _dataset(args):
    from ..datasets import open_dataset

    return open_dataset(config_from(args, **data_override(args)))


def _trace(args, ds=None):
    """--trace, else a session of the dataset's test split (Dyn. Push where there is one)."""
    from ..traces.loaders import Bounds, load_any

    if getattr(args, "trace", None):
        tr = load_any(args.trace, bounds=Bounds.of(config_from(args).data))
    else:
        test = (ds or _dataset(args)).split.test
        tr = next((t for t in test if t.activity == "dyn_push"), test[0])
    n = int(args.seconds * 1000)
    if n < 10:
        raise XhapError(f"--seconds must be at least 0.01, got {args.seconds}")
    if n > len(tr):
        raise XhapError(f"--seconds {args.seconds} is longer than the trace "
                        f"({len(tr) / 1000:.1f} s)")
    return tr.slice(0, n)


def _loss_mask(args, n):
    import numpy as np

    from ..link.loss import loss_model
    from ..resources import require_memory

    # a bool per packet, and at worst (every packet lost) an int64 index or a float64 draw each
    require_memory(17 * n, f"--packets {n:,}", "ask for fewer packets")
    loss = {"link": "snr"}.get(args.loss, args.loss)       # "link": its name before the registry
    cfg = config_from(args, **{"link.loss.model": loss})
    mask = np.zeros(n, dtype=bool)          # streamed: a long session holds only its mask
    mask[loss_model(cfg.link).lost_steps(n, cfg.seed, "teleop", args.snr_db)] = True
    return mask


def _common(p, trace=True):
    if trace:
        p.add_argument("--trace", metavar="PATH",
                       help="default: the Dyn. Push (else the first) test session of --data")
        p.add_argument("--data", metavar="PATH",
                       help="dataset folder or dataset.toml (default: the built-in one)")
        add_world_arg(p)
        p.add_argument("--seconds", type=finite("--seconds", 0.01, 3600.0), default=5.0)
    p.add_argument("--config", metavar="FILE")


def _backend_arg(p, c: bool = False):
    from ..realtime.backends import BACKENDS  # light: names only

    p.add_argument("--backend", choices=["auto", *BACKENDS, *(["c"] if c else [])],
                   default="auto",
                   help="inference backend (auto: the model's first that works here, e.g. the "
                        "native kernel for xhap if it builds"
                        + ("; c: the operator's loop is libxhap's xhap-operator, in C)" if c
                           else ")"))
    p.add_argument("--spin", action="store_true",
                   help="poll without sleeping from the prepare to the deadline (warm caches; "
                        "wants a core of its own)")


def _window(args, est) -> int:
    from ..estimators import window_of

    return window_of(est, config_from(args).data.window)


def _estimator(args, ds=None):
    """The estimator on its backend (weights from --weights-dir when given); a warning when
    its weights were trained on other data than ``ds``."""
    from ..estimators.loading import foreign_weights, weights_path
    from ..estimators.spec import shipped_path
    from ..realtime.backends import open_estimator

    cfg = config_from(args, **data_override(args))
    if args.model == "best":
        from ..evaluation import select_best

        sel = ds if ds is not None else _dataset(args)
        args.model, _ = select_best(sel, args.weights_dir, cfg.data.world, cfg.data.window)
        print(f"--model best: {args.model} (the selection split's choice)", file=sys.stderr)
        if sel.split.val_is_test:
            warn("the selection split is the reported one here (the same held-out sessions)")
    weights, notes = weights_path(args.model, args.weights_dir)
    if args.backend == "c":              # the loaded receiver: written as libxhap's bundle
        from ..estimators import get

        _runs_on(args.model, "c")
        est = get(args.model).load(weights, cfg.data.world)
        est.backend = "c"
    else:
        est = open_estimator(args.model, args.backend, weights, cfg.data.world)
    w = foreign_weights(args.model, est, ds) if ds is not None else None
    # its hand-over in a burst (restoration.handover: the recorded choice, none or N)
    folder = Path(args.weights_dir) if args.weights_dir else shipped_path(args.model,
                                                                           cfg.data.world).parent
    ho, why = handover.resolve(cfg.restoration.handover, cfg.restoration.handover_blend, est,
                               args.model, folder)
    handover.attach(est, ho)
    for line in notes + ([w] if w else []) + ([why] if why else []):
        warn(line)
    return est, est.backend


def register(sub) -> None:
    t = sub.add_parser("teleop", help="networked teleoperation over UDP (loopback)")
    tsub = t.add_subparsers(dest="teleop_cmd", required=True,
                            metavar="{serve,emulate,operator,demo}")
    p = tsub.add_parser("serve", help="teleoperator: replay a trace at 1 kHz to --to")
    p.add_argument("--to", required=True, metavar="HOST:PORT")
    _common(p)
    p.set_defaults(func=run_serve)
    p = tsub.add_parser("emulate", help="loss emulator between --listen and --to")
    p.add_argument("--listen", required=True, metavar="HOST:PORT")
    p.add_argument("--to", required=True, metavar="HOST:PORT")
    p.add_argument("--snr-db", type=finite("--snr-db", -100.0, 200.0), default=20.0)
    p.add_argument("--loss", metavar="MODEL",
                   help="a registered loss model (link.loss.model; default snr, the link "
                        "model at --snr-db): snr, gilbert-elliott (link.loss.p_gb ...), trace "
                        "(link.loss.trace)")
    p.add_argument("--packets", type=positive_int("--packets"), default=10 ** 6)
    _common(p, trace=False)
    p.set_defaults(func=run_emulate)
    p = tsub.add_parser("operator", help="operator: receive on --listen, restore, log")
    p.add_argument("--listen", required=True, metavar="HOST:PORT")
    p.add_argument("--peer", metavar="HOST:PORT",
                   help="hear only this source (teleop.peer; default: the source the clock "
                        "synchronises on)")
    p.add_argument("--model", default="xhap")
    p.add_argument("--weights-dir", metavar="DIR", help="weights from DIR (xhap train --out)")
    _backend_arg(p)
    p.add_argument("--threshold", type=finite("--threshold", 0.0, 100.0, lo_open=True),
                   default=0.1,
                   help="restoration threshold T_thr (N) against the replayed trace")
    add_json_arg(p)
    _common(p)
    p.set_defaults(func=run_operator)
    p = tsub.add_parser("demo", help="all three on loopback; compare with the offline engine")
    p.add_argument("--snr-db", type=finite("--snr-db", -100.0, 200.0), default=20.0)
    p.add_argument("--loss", metavar="MODEL",
                   help="a registered loss model (link.loss.model; default snr, the link "
                        "model at --snr-db): snr, gilbert-elliott (link.loss.p_gb ...), trace "
                        "(link.loss.trace)")
    p.add_argument("--model", default="xhap",
                   help="an estimator, or 'best': the one the selection split favours")
    p.add_argument("--weights-dir", metavar="DIR", help="weights from DIR (xhap train --out)")
    _backend_arg(p, c=True)
    p.add_argument("--threshold", type=finite("--threshold", 0.0, 100.0, lo_open=True),
                   default=0.1)
    p.add_argument("--codec", choices=["none", "deadband", "predictive"], default=None,
                   help="send a perceptually coded stream (codec.model; docs/codec.md): "
                        "deadband (--model restores once a loss is known) or predictive "
                        "(--model predicts); default none, a packet per ms")
    p.add_argument("--k", type=finite("--k", 0.0, 10.0), help="the codec's Weber fraction "
                   "(codec.k)")
    add_json_arg(p)
    _common(p)
    p.set_defaults(func=run_demo)


def run_serve(args) -> int:
    import threading
    import time

    from ..realtime.teleop import serve

    _precheck(args)
    tr = _trace(args)
    n = serve(tr.force.astype("float32"), _addr(args.to), time.monotonic() + 0.1,
              threading.Event())
    print(f"sent {n} packets")
    return 0


def run_emulate(args) -> int:
    import threading

    from ..realtime.teleop import emulate

    _precheck(args)
    drop = _loss_mask(args, args.packets)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(_addr(args.listen))
    stats: dict = {}
    try:
        emulate(s, _addr(args.to), drop, threading.Event(), stats)
    except KeyboardInterrupt:
        pass
    print(stats)
    return 0


def run_operator(args) -> int:
    from ..realtime.teleop import operate, summary

    _precheck(args)
    ds = None if args.trace else _dataset(args)
    est, backend = _estimator(args, ds)  # first: a missing backend fails before any work
    tr = _trace(args, ds)
    cfg = config_from(args)
    t = cfg.teleop
    peer = args.peer or t.peer
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(_addr(args.listen))
    log = operate(s, tr.operator.astype("float32"), est, _window(args, est), None,
                  spin=args.spin, peer=_resolve(peer) if peer else None,
                  max_force_n=cfg.data.max_force_n, sync_packets=t.sync_packets,
                  tolerance_s=t.clock_tolerance_ms / 1e3, resync_s=t.resync_ms / 1e3)
    out = {"backend": backend, **summary(log, tr.force, args.threshold)}
    emit(args, out, [(k, v) for k, v in out.items() if k != "datagrams"]
         + list(out["datagrams"].items()))
    return 0


def run_demo(args) -> int:
    from ..realtime.teleop import demo

    _precheck(args)
    ds = None if args.trace else _dataset(args)
    est, backend = _estimator(args, ds)
    tr = _trace(args, ds)
    drop = _loss_mask(args, len(tr))
    cfg = config_from(args, **{"codec.model": args.codec, "codec.k": args.k})
    if cfg.codec.model != "none":
        from ..codec.stream import heartbeat_samples
        from ..estimators.classical import ZeroOrderHold
        from ..realtime.coded import demo_coded

        c = cfg.codec
        deadband = c.model == "deadband"
        pred = ZeroOrderHold() if deadband else est
        rest = est if deadband and args.model != "zoh" else None
        res = {"backend": backend, "codec": c.model, "k": c.k,
               **demo_coded(tr, pred, rest, _window(args, est), drop, c.k, c.a_n,
                            heartbeat_samples(c.heartbeat_ms, tr.rate_hz), c.k_jnd)}
        emit(args, res, [(k, v) for k, v in res.items() if k != "datagrams"])
        return 0
    if backend == "c":
        from ..realtime.teleop_c import demo_c

        res = {"backend": backend, **demo_c(tr, est, _window(args, est), drop, args.threshold)}
    else:
        res = {"backend": backend, **demo(tr, est, _window(args, est), drop,
                                          args.threshold, spin=args.spin)}
    emit(args, res, [(k, v) for k, v in res.items() if k != "datagrams"])
    return 0
