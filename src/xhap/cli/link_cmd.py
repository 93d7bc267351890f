"""``xhap link plr``, ``xhap link min-snr``, ``xhap link bler`` and ``xhap link calibrate``."""

from __future__ import annotations

from ..errors import XhapError
from .common import SNR_DB, add_config_arg, add_json_arg, config_from, emit, finite, positive_int


def _link_options(p) -> None:
    p.add_argument("--mcs", help="qpsk, 16qam or bpsk")
    p.add_argument("--code-rate", type=finite("--code-rate"), help="code rate R in (0, 1]")
    p.add_argument("--rho", type=finite("--rho"), help="shadowing correlation in [0, 1)")
    p.add_argument("--sigma-sh-db", type=finite("--sigma-sh-db"), help="shadowing std (dB)")
    p.add_argument("--l-div", type=positive_int("--l-div"), help="diversity branches")
    p.add_argument("--snr-process", help="ar1 (default) or literal")
    p.add_argument("--fec", help="FEC model: heuristic (default, the paper's) or nr-ldpc "
                                 "(5G NR LDPC BLER table from Sionna)")
    add_config_arg(p)
    add_json_arg(p)


def _cfg(args, **extra):
    return config_from(args, **{"link.mcs": args.mcs, "link.code_rate": args.code_rate,
                                "link.rho": args.rho, "link.sigma_sh_db": args.sigma_sh_db,
                                "link.l_div": args.l_div, "link.snr_process": args.snr_process,
                                "link.fec.model": args.fec},
                       **extra)


def _executor_options(p) -> None:
    p.add_argument("--workers", type=positive_int("--workers", allow_zero=True),
                   help="processes for the segments and seeds (config executor.workers; "
                        "0: one per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run them on a Dask cluster instead (config executor.scheduler)")


def _exec_override(args) -> dict:
    return {"executor.workers": args.workers, "executor.scheduler": args.scheduler}


def _executor(cfg):
    from ..executor import Executor

    return Executor(cfg.executor.workers, cfg.executor.scheduler)


def register(sub) -> None:
    link = sub.add_parser("link", help="wireless link model (paper Sec. III)")
    lsub = link.add_subparsers(dest="link_cmd", required=True,
                               metavar="{plr,min-snr,bler,calibrate}")

    p = lsub.add_parser("plr", help="simulate the packet loss rate at one mean SNR (or of "
                        "the configured loss model, link.loss.model)")
    p.add_argument("--snr-db", type=finite("--snr-db", *SNR_DB),
                   help="mean SNR (dB); needed by an SNR-driven loss model (the default snr)")
    p.add_argument("--steps", type=positive_int("--steps"), default=1_000_000)
    p.add_argument("--seed", type=int, help="root seed (default: config seed)")
    _executor_options(p)
    _link_options(p)
    p.set_defaults(func=run_plr)

    p = lsub.add_parser("min-snr", help="minimum mean SNR for a target PLR (bisection)")
    p.add_argument("--target-plr", type=finite("--target-plr", 0.0, 1.0, lo_open=True))
    p.add_argument("--steps", type=positive_int("--steps"))
    p.add_argument("--seeds", type=positive_int("--seeds"))
    p.add_argument("--seed", type=int)
    _executor_options(p)
    _link_options(p)
    p.set_defaults(func=run_min_snr)

    p = lsub.add_parser("bler", help="the 5G NR LDPC BLER table of one MCS (Sionna, AWGN)")
    p.add_argument("--snr-db", type=finite("--snr-db", *SNR_DB),
                   help="the BLER at this Es/N0 (dB) instead of the whole table")
    _link_options(p)
    p.set_defaults(func=run_bler)

    p = lsub.add_parser("calibrate", help="the FEC gain G0 for which the analytic "
                        "no-restoration minimum SNR equals a target (the 6.93 dB default)")
    p.add_argument("--target-db", type=finite("--target-db", *SNR_DB), default=30.82,
                   help="minimum SNR to land on (default: the paper's 30.82 dB)")
    p.add_argument("--target-plr", type=finite("--target-plr", 0.0, 1.0, lo_open=True))
    _link_options(p)
    p.set_defaults(func=run_calibrate)


# docs/benchmarks.md: ~2e7 packet-steps/s streamed on the 2-core reference machine
STEPS_PER_S = 2e7
MAX_STEPS = 10**13          # about 6 days of simulation there


MIN_EXPECTED_LOSSES = 10   # a PLR target the run resolves: ~10 losses allowed at the target


def run_plr(args) -> int:
    if args.steps > MAX_STEPS:
        days = args.steps / STEPS_PER_S / 86400
        raise XhapError(f"--steps {args.steps:.3g} would take about {days:,.0f} days at "
                        f"~{STEPS_PER_S:.0e} steps/s; at most {MAX_STEPS:.0e}")
    cfg = _cfg(args, seed=args.seed, **_exec_override(args))
    from ..link import analytic_plr, loss_model, simulate_plr
    from ..link.snr_process import process_for

    model = loss_model(cfg.link)
    if cfg.link.loss.model != "snr":      # any other registered model, plugins included
        if model.snr_driven and args.snr_db is None:
            raise XhapError(f"the loss model {cfg.link.loss.model!r} is SNR-driven: give "
                            f"--snr-db")
        n = len(model.lost_steps(args.steps, cfg.seed, "plr", args.snr_db))
        out = {"loss_model": cfg.link.loss.model, "snr_driven": bool(model.snr_driven),
               "plr": n / args.steps, "lost": n, "steps": args.steps,
               "snr_db": args.snr_db if model.snr_driven else None}
        emit(args, out, list(out.items()))
        return 0
    if args.snr_db is None:
        raise XhapError("--snr-db is needed: the snr loss model is driven by the mean SNR")

    with _executor(cfg) as ex:
        res = simulate_plr(cfg.link, args.snr_db, args.steps, cfg.seed, progress=True,
                           executor=ex)
    out = res.to_dict()
    if process_for(cfg.link).stationary:        # the marginal analytic_plr integrates
        out["analytic_plr"] = analytic_plr(args.snr_db, cfg.link)
    rows = [(k, v) for k, v in out.items()]
    emit(args, out, rows)
    return 0


def run_min_snr(args) -> int:
    cfg = _cfg(args, seed=args.seed, **{"search.target_plr": args.target_plr,
                                        "search.steps": args.steps, "search.seeds": args.seeds},
               **_exec_override(args))
    s = cfg.search
    if s.target_plr * s.steps < MIN_EXPECTED_LOSSES:
        raise XhapError(f"a target PLR of {s.target_plr:.3g} cannot be observed in {s.steps:,} "
                        f"steps (it allows {s.target_plr * s.steps:.3g} losses; at least "
                        f"{MIN_EXPECTED_LOSSES} are needed): use --steps >= "
                        f"{MIN_EXPECTED_LOSSES / s.target_plr:.3g}")
    from ..link import min_snr

    with _executor(cfg) as ex:
        res = min_snr(cfg.link, cfg.search, cfg.seed, progress=True, executor=ex)
    out = res.to_dict()
    out.update(mcs=cfg.link.mcs, code_rate=cfg.link.code_rate)
    rows = [("min_snr_db", out["min_snr_db"]), ("spread_db", out["spread_db"]),
            ("seeds", out["seeds"]), ("per_seed_db", ", ".join(f"{v:.2f}" for v in
                                                               out["per_seed_db"])),
            ("target_plr", out["target_plr"]), ("steps", out["steps"]),
            ("mcs", out["mcs"]), ("code_rate", out["code_rate"])]
    if res.at_lo_bound:
        rows.append(("bound", out["bound"]))
    emit(args, out, rows)
    return 0


def run_bler(args) -> int:
    cfg = _cfg(args)
    from ..errors import XhapError
    from ..link import nr_ldpc

    if cfg.link.fec.model != "nr-ldpc":
        raise XhapError("xhap link bler prints the NR-LDPC table: pass --fec nr-ldpc (the "
                        "heuristic model has no BLER table)")
    link = cfg.link
    t = nr_ldpc.table_for(link.mcs, link.code_rate, link.packet_bits)
    out = nr_ldpc.describe(t)
    if args.snr_db is not None:
        out = {"snr_db": args.snr_db, "bler": float(nr_ldpc.bler(t, args.snr_db)),
               "mcs": t.mcs, "code_rate": t.code_rate, "k": t.k, "n": t.n}
        emit(args, out, list(out.items()))
        return 0
    if getattr(args, "json", False):
        emit(args, out)
        return 0
    print(f"{t.mcs} R = {t.code_rate:g}, K = {t.k}, N = {t.n} (Sionna "
          f"{nr_ldpc.metadata().get('sionna_version')}, AWGN, Es/N0)")
    for s_db, b, n, e in zip(out["snr_db"], out["bler"], out["blocks"], out["errors"]):
        print(f"{s_db:7.2f} dB  {b:.3e}  ({e}/{n})")
    return 0


def run_calibrate(args) -> int:
    cfg = _cfg(args, **{"search.target_plr": args.target_plr})
    from ..errors import XhapError
    from ..link.calibrate import analytic_min_snr, calibrate_fec_gain

    if cfg.link.fec.model != "heuristic":
        raise XhapError("xhap link calibrate fits the heuristic FEC gain; the nr-ldpc model "
                        "has no free parameter")
    g0 = calibrate_fec_gain(cfg.link, args.target_db, cfg.search.target_plr)
    out = {"gain_db": g0, "target_min_snr_db": args.target_db,
           "target_plr": cfg.search.target_plr, "mcs": cfg.link.mcs,
           "code_rate": cfg.link.code_rate,
           "default_gain_db": cfg.link.fec.gain_db,
           "analytic_min_snr_db_at_default": analytic_min_snr(cfg.link, cfg.search.target_plr)}
    emit(args, out, list(out.items()))
    return 0
