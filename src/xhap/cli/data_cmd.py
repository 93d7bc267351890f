"""``xhap data generate | inspect | plot``."""

from __future__ import annotations

from pathlib import Path

from ..errors import XhapError
from ..outputs import check_file, check_folder, fresh_folder
from .common import (
    add_config_arg,
    add_json_arg,
    add_world_arg,
    config_from,
    emit,
    finite,
    positive_int,
    printable,
)


def register(sub) -> None:
    data = sub.add_parser("data", help="haptic traces: simulate, inspect, plot")
    dsub = data.add_subparsers(dest="data_cmd", required=True,
                               metavar="{generate,index,inspect,plot}")

    p = dsub.add_parser("generate", help="simulate sessions into a folder (NPZ, or CSV)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--activities", nargs="+", metavar="NAME")
    p.add_argument("--repetitions", type=positive_int("--repetitions"))
    p.add_argument("--seed", type=int)
    p.add_argument("--duration-s", type=finite("--duration-s", 1.0, 3600.0))
    p.add_argument("--format", choices=["npz", "csv"], default="npz")
    add_world_arg(p)
    p.add_argument("--device", choices=["omni", "falcon"],
                   help="the virtual world's device profile (data.device; default omni)")
    p.add_argument("--profile", choices=["stiff-contact", "light-contact"],
                   help="the virtual world's scene profile (data.profile; default "
                        "stiff-contact)")
    add_config_arg(p)
    p.set_defaults(func=run_generate)

    p = dsub.add_parser("index", help="the sessions, activities and splits of a dataset "
                        "folder or dataset.toml, before anything is trained")
    p.add_argument("path")
    add_config_arg(p)
    add_json_arg(p)
    p.set_defaults(func=run_index)

    p = dsub.add_parser("inspect", help="summarise a trace file or Kinaesthetic session")
    p.add_argument("path")
    add_config_arg(p)
    add_json_arg(p)
    p.set_defaults(func=run_inspect)

    p = dsub.add_parser("plot", help="position, velocity and force over time, contact shaded")
    p.add_argument("path")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--start-s", type=finite("--start-s", 0.0), default=None)
    p.add_argument("--seconds", type=finite("--seconds", 0.0, lo_open=True), default=None)
    add_config_arg(p)
    p.set_defaults(func=run_plot)


def run_generate(args) -> int:
    from ..traces import formats
    from ..traces.dataset import generate

    overrides = {"seed": args.seed, "data.repetitions": args.repetitions,
                 "data.val_repetitions": [], "data.test_repetitions": [],
                 "data.duration_s": args.duration_s,
                 "data.world": args.world, "data.device": args.device,
                 "data.profile": args.profile}
    if args.activities:
        overrides["data.activities"] = list(args.activities)
    cfg = config_from(args, **overrides)
    d = cfg.data
    out = check_folder(Path(args.out))        # new or empty: nothing of the user's is replaced
    with fresh_folder(out) as tmp:            # filled beside it, renamed when complete
        paths = generate(tmp, d.activities, d.repetitions, cfg.seed, d.duration_s,
                         world=d.world, device=d.device, profile=d.profile)
        if args.format == "csv":
            new = []
            for p in paths:
                new.append(formats.save_csv(formats.load_npz(p), p.with_suffix(".csv")))
                p.unlink()
            paths = new
        names = [p.name for p in paths]
    for n in names:
        print(out / n)
    return 0


def run_index(args) -> int:
    from ..datasets import open_dataset

    ds = open_dataset(config_from(args), args.path)
    ix = ds.index()
    if args.json:
        emit(args, ix)
        return 0
    print(f"dataset {printable(ds.describe())}")
    print(f"{'path':<40} {'activity':<14} {'rep':>3} {'format':<12} {'samples':>8} "
          f"{'rate Hz':>8} {'offset s':>9}")
    for r in ix["sessions"]:
        off = "" if r["clock_offset_s"] is None else f"{r['clock_offset_s']:.3f}"
        print(f"{printable(r['path']):<40} {printable(r['activity']):<14} "
              f"{r['repetition']:>3} {r['format']:<12} {r['samples']:>8} {r['rate_hz']:>8.1f} "
              f"{off:>9}")
    for part, names in ix["splits"].items():
        print(f"{part}: {', '.join(printable(n) for n in names)}")
    by = ", ".join(f"{a} by {h}" for a, h in ix["split_by"].items())
    print(f"split: {by}" + ("; selection and test share the held-out sessions"
                            if ix["val_is_test"] else ""))
    if ix["skipped"]:
        print(f"skipped (not a trace): {', '.join(printable(n) for n in ix['skipped'])}")
    return 0


def run_inspect(args) -> int:
    from ..features import regime, summary
    from ..traces.loaders import Bounds, load_any

    tr = load_any(args.path, bounds=Bounds.of(config_from(args).data))
    if len(tr) < 3:
        raise XhapError(f"{args.path}: {len(tr)} samples, too short to summarise (force jerk "
                        f"needs at least 3)")
    s = summary(tr)
    out = {"samples": s["samples"], "rate_hz": tr.rate_hz, "duration_s": tr.duration_s,
           "force_abs_max_n": s["force_abs_max_n"], "activity": tr.activity,
           "source": tr.meta.get("source", "unknown"),
           "force_rate_mean": dict(zip("xyz", s["force_rate_mean"])),
           "force_jerk_mean": dict(zip("xyz", s["force_jerk_mean"])),
           "force_rate_p99": dict(zip("xyz", s["force_rate_p99"])),
           "force_jerk_p99": dict(zip("xyz", s["force_jerk_p99"]))}
    if "clock_offset_s" in tr.meta:
        out["clock_offset_s"] = tr.meta["clock_offset_s"]
    if "contact_fraction" in s:
        out["contact_fraction"] = s["contact_fraction"]
    if "world" in tr.meta:
        out["world"] = tr.meta["world"]
    out["regime"] = regime([tr])
    rows = [(k, ", ".join(f"{a}={v:.4g}" for a, v in val.items()) if isinstance(val, dict)
             else val) for k, val in out.items()]
    emit(args, out, rows)
    return 0


def run_plot(args) -> int:
    import numpy as np

    from ..plotting import save_figure
    from ..traces.loaders import Bounds, load_any

    check_file(args.out, inputs=[args.path], force=args.force)
    tr = load_any(args.path, bounds=Bounds.of(config_from(args).data))
    if args.start_s is not None or args.seconds is not None:
        t0 = tr.t[0] + (args.start_s or 0.0)
        t1 = t0 + (args.seconds if args.seconds is not None else tr.duration_s)
        k = np.flatnonzero((tr.t >= t0) & (tr.t <= t1))
        if k.size < 2:
            raise XhapError("the requested time range holds no samples")
        tr = tr.slice(int(k[0]), int(k[-1]) + 1)

    def draw(axes):
        for ax, (arr, label) in zip(axes, [(tr.pos * 1e3, "position (mm)"),
                                           (tr.vel * 1e3, "velocity (mm/s)"),
                                           (tr.force, "force (N)")]):
            for j, c in enumerate("xyz"):
                ax.plot(tr.t, arr[:, j], lw=0.8, label=c)
            ax.set_ylabel(label)
            if tr.contact is not None:
                ax.fill_between(tr.t, 0, 1, where=tr.contact > 0, color="0.85",
                                transform=ax.get_xaxis_transform(), step="mid", label="contact")
        axes[0].legend(loc="upper right", ncol=4, fontsize=8)
        axes[-1].set_xlabel("time (s)")

    path = save_figure(args.out, draw, nrows=3, size=(10, 7),
                       title=f"{tr.activity} ({tr.meta.get('source', '')})")
    print(path)
    return 0
