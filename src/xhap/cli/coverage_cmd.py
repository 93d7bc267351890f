"""``xhap coverage`` (d_max for a required SNR) and ``xhap coverage curve`` (p_cov(d))."""

from __future__ import annotations

from pathlib import Path

from .common import SNR_DB, add_config_arg, add_json_arg, config_from, emit, finite


def _cov_options(p, multi: bool) -> None:
    p.add_argument("--snr-req-db", type=finite("--snr-req-db", *SNR_DB),
                   nargs="+" if multi else None,
                   required=multi, help="required SNR (dB)" + (" (one or more)" if multi else ""))
    p.add_argument("--target", type=finite("--target"), help="coverage target p* in (0, 1)")
    p.add_argument("--noise-floor", choices=["paper", "ktb"],
                   help="paper: -90 dBm as stated; ktb: -174 + 10log10(B) + NF")
    p.add_argument("--nlos-model", choices=["standard", "optional"])
    add_config_arg(p)


def _cfg(args):
    return config_from(args, **{"coverage.target": args.target,
                                "coverage.noise_floor": args.noise_floor,
                                "coverage.nlos_model": args.nlos_model})


def register(sub) -> None:
    cov = sub.add_parser("coverage", help="UMa coverage and cell-edge distance (Sec. VI-A)")
    _cov_options(cov, multi=False)
    add_json_arg(cov)
    csub = cov.add_subparsers(dest="coverage_cmd", metavar="{curve}")
    p = csub.add_parser("curve", help="p_cov versus distance as CSV and PNG")
    _cov_options(p, multi=True)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="a run folder: new, or an earlier run (replaced when this one completes)")
    p.add_argument("--force", action="store_true",
                   help="replace --out even when it holds files that are not an xhap run")
    p.set_defaults(func=run_curve)
    cov.set_defaults(func=run_dmax, _parser=cov)


def run_dmax(args) -> int:
    from ..coverage.budget import d_max, noise_floor_dbm, pl_max_db

    if args.snr_req_db is None:
        args._parser.error("the following arguments are required: --snr-req-db")
    cfg = _cfg(args)
    c = cfg.coverage
    d = d_max(args.snr_req_db, c)
    bound = d >= c.d_max_m
    out = {"d_max_m": d, "d_max_at_search_limit": bound,
           "pl_max_db": pl_max_db(args.snr_req_db, c), "snr_req_db": args.snr_req_db,
           "target": c.target, "noise_floor_dbm": noise_floor_dbm(c), "nlos_model": c.nlos_model}
    rows = [(k, f">= {v:g} (search limit, coverage.d_max_m)" if k == "d_max_m" and bound else v)
            for k, v in out.items() if k != "d_max_at_search_limit"]
    emit(args, out, rows)
    return 0


def run_curve(args) -> int:
    from ..coverage.budget import coverage_curve, d_max
    from ..io import write_csv
    from ..outputs import check_run_folder, run_folder, seal
    from ..plotting import save_figure

    cfg = _cfg(args)
    c = cfg.coverage
    out = check_run_folder(Path(args.out), args.force)    # refused before the work
    curves = []
    for s in args.snr_req_db:
        d, p = coverage_curve(s, c)
        curves.append((s, d, p, d_max(s, c)))
    d = curves[0][1]
    header = ["distance_m"] + [f"p_cov_snr{s:g}db" for s, *_ in curves]
    rows = [[float(d[i])] + [float(cv[2][i]) for cv in curves] for i in range(d.size)]

    def draw(ax):
        for s, dd, p, dm in curves:
            ax.semilogx(dd, p, label=f"SNR_req {s:g} dB: d_max {dm:.1f} m")
        ax.axhline(c.target, color="k", ls="--", lw=0.8)
        ax.set_xlabel("cell-edge distance d (m)")
        ax.set_ylabel("coverage probability")
        ax.set_ylim(0, 1.02)
        ax.legend()

    with run_folder(out, args.force) as tmp:               # complete or absent
        write_csv(tmp / "coverage_curve.csv", header, rows)
        save_figure(tmp / "coverage_curve.png", draw)
        seal(tmp, {"command": "xhap coverage curve", "snr_req_db": list(args.snr_req_db)})
    print(f"wrote {out / 'coverage_curve.csv'} and {out / 'coverage_curve.png'}")
    return 0
