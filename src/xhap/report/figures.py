"""Every figure of the report, drawn from the results dictionary (one function per figure)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import save_figure

FLOOR = 1e-7   # effective PLR 0 is drawn at this floor on log axes
COLORS = {"baseline": "k", "xhap": "C3", "tcn": "C0", "convlstmtran": "C2", "zoh": "C7",
          "linear": "C8", "ridge": "C4"}


def _c(name):
    return COLORS.get(name, None)


def snr_vs_threshold(res: dict, out: Path) -> Path:
    items = list(res["min_snr"].items())

    def draw(axes):
        axes = np.atleast_1d(axes)
        for ax, (mcs, models) in zip(axes, items):
            for name, rows in models.items():
                if name == "deployable":
                    continue
                T = [r["threshold"] for r in rows]
                v = [r["min_snr_db"] for r in rows]
                e = [r["spread_db"] for r in rows]
                ls = "--" if name == "baseline" else "-"
                ax.errorbar(T, v, yerr=e, ls=ls, marker="o", ms=3, color=_c(name), label=name,
                            capsize=2)
            ax.set_title(f"{mcs} (paper mode)")
            ax.set_xlabel("restoration threshold T_thr (N)")
            ax.set_ylabel("minimum SNR for effective PLR 1e-5 (dB)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)

    return save_figure(out / "snr_vs_threshold.png", draw, ncols=len(items), size=(11, 4.2))


def cell_edge(res: dict, out: Path) -> Path:
    cov = res["coverage"]

    def draw(ax):
        for name, r in cov["models"].items():
            ax.semilogx(r["distance_m"], r["p_cov"], color=_c(name),
                        label=f"{name}: {r['snr_req_db']:.1f} dB, d_max {r['d_max_m']:.0f} m")
        ax.axhline(cov["target"], color="k", ls=":", lw=0.8)
        ax.set_xlabel("cell-edge distance (m)")
        ax.set_ylabel("coverage probability")
        ax.set_title(f"T_thr = {cov['threshold']} N, {cov['mcs']}")
        ax.set_ylim(0.5, 1.005)
        ax.set_xlim(20, 2000)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    return save_figure(out / "cell_edge.png", draw, size=(7, 4.5))


def mcs_all(res: dict, out: Path) -> Path:
    m = res["mcs"]
    snrs = sorted({p["snr_db"] for p in m["points"]})
    styles = ["-", "--", ":", "-."]
    mcs_names = list(dict.fromkeys(p["mcs"] for p in m["points"]))

    def draw(axes):
        for ax, s in zip(np.atleast_1d(axes), snrs):
            for p in m["points"]:
                if p["snr_db"] != s or p["mode"] != "paper":
                    continue
                y = np.maximum(p["effective_plr"], FLOOR)
                ax.semilogy(m["thresholds"], y, color=_c(p["model"]),
                            ls=styles[mcs_names.index(p["mcs"]) % 4],
                            label=f"{p['model']} {p['mcs']}")
            ax.axhline(1e-5, color="k", lw=0.8, ls=":")
            ax.set_title(f"SNR = {s:g} dB")
            ax.set_xlabel("restoration threshold T_thr (N)")
            ax.set_ylabel("effective PLR")
            ax.grid(alpha=0.3)
        np.atleast_1d(axes)[0].legend(fontsize=5, ncol=2)

    return save_figure(out / "mcs_all.png", draw, ncols=len(snrs), size=(12, 4.5))


def burst_error(res: dict, out: Path) -> Path:
    b = res["burst"]
    snrs = sorted({p["snr_db"] for p in b["points"]})

    def draw(axes):
        axes = np.atleast_2d(axes)
        for i, s in enumerate(snrs):
            for j, T in enumerate(b["thresholds"]):
                ax = axes[i, j]
                for p in b["points"]:
                    if p["snr_db"] != s or p["mode"] != "paper":
                        continue
                    L = [int(k) for k in p["by_length"]]
                    y = [max(p["by_length"][str(k)]["effective_plr"][j], FLOOR) for k in L]
                    ax.semilogy(L, y, marker="o", ms=3, color=_c(p["model"]), label=p["model"])
                ax.axhline(1e-5, color="k", lw=0.8, ls=":")
                ax.set_title(f"SNR {s:g} dB, T_thr {T} N")
                ax.set_xlabel("burst length (packets)")
                ax.set_ylabel("effective PLR")
                ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=6)

    return save_figure(out / "burst_error.png", draw, nrows=len(snrs),
                       ncols=len(b["thresholds"]), size=(11, 8))


def network_capacity(res: dict, out: Path) -> Path:
    c = res["capacity"]

    def draw(ax):
        for name, r in c["models"].items():
            ax.plot(c["bandwidths_mhz"], r["admitted"], marker="o", color=_c(name),
                    ls="--" if name == "baseline" else "-",
                    label=f"{name} @ {r['snr_db']:g} dB")
        ax.set_xlabel("bandwidth (MHz)")
        ax.set_ylabel("admitted haptic users")
        ax.set_title(f"T_thr = {c['threshold']} N, effective PLR <= {c['target_plr']:g}")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)

    return save_figure(out / "network_capacity.png", draw, size=(7, 4.5))


def model_figures(res: dict, out: Path) -> list[Path]:
    mt = res["model_table"]
    figs = mt["figures"]
    models = figs["models"]
    paths = []
    ex = figs.get("excerpt")
    if ex:
        def draw_est(ax):
            t = np.arange(len(ex["truth"])) / 1000.0
            ax.plot(t, ex["truth"], "k", lw=1.5, label="truth")
            for n, y in ex["models"].items():
                ax.plot(t, y, lw=0.8, color=_c(n), label=n)
            ax.set_xlabel("time in excerpt (s)")
            ax.set_ylabel("|force| (N)")
            ax.set_title("Dyn. Push: one-step estimates vs truth")
            ax.legend(fontsize=7)

        paths.append(save_figure(out / "estimated_vs_truth.png", draw_est, size=(9, 4)))
        if "xhap_hard" in ex:
            def draw_eh(ax):
                t = np.arange(len(ex["truth"])) / 1000.0
                ax.plot(t, ex["truth"], "k", lw=1.2, label="truth")
                ax.plot(t, ex["models"]["xhap"], color=_c("xhap"), lw=0.8, label="xhap")
                ax.fill_between(t, 0, 1, where=np.asarray(ex["xhap_hard"]), color="C1",
                                alpha=0.25, transform=ax.get_xaxis_transform(),
                                label="hard (error > 0.05 N)")
                ax.set_xlabel("time in excerpt (s)")
                ax.set_ylabel("|force| (N)")
                ax.legend(fontsize=7)

            paths.append(save_figure(out / "easy_hard.png", draw_eh, size=(9, 4)))

    def draw_mse(ax):
        names = [n for n in models if "mse_dyn_push" in models[n]]
        ax.bar(names, [models[n]["mse_dyn_push"] for n in names],
               color=[_c(n) for n in names])
        ax.set_yscale("log")
        ax.set_ylabel("MSE on Dyn. Push (N^2)")

    paths.append(save_figure(out / "mse_models.png", draw_mse, size=(7, 4)))

    def draw_roll(axes):
        for ax, a in zip(axes, ("dyn_push", "rb_push_hold")):
            for n, f in models.items():
                if a in f:
                    r = f[a]["rolling_mse"]
                    ax.semilogy(np.arange(len(r)) * 50 / 1000.0, r, color=_c(n), label=n)
            ax.set_title(f"{a}: rolling MSE (5000 samples)")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("MSE (N^2)")
        axes[0].legend(fontsize=7)

    paths.append(save_figure(out / "rolling_mse.png", draw_roll, ncols=2, size=(11, 4)))

    def draw_curve(axes):
        T = figs["curve_thresholds"]
        for ax, a in zip(axes, ("dyn_push", "rb_push_hold")):
            for n, f in models.items():
                if a in f:
                    ax.plot(T, np.asarray(f[a]["restoration_curve"]) * 100, color=_c(n),
                            label=n)
            ax.set_title(f"{a}: restoration rate")
            ax.set_xlabel("restoration threshold (N)")
            ax.set_ylabel("restored (%)")
        axes[0].legend(fontsize=7)

    paths.append(save_figure(out / "restoration_rate_vs_threshold.png", draw_curve, ncols=2,
                             size=(11, 4)))

    def draw_dyn(axes):
        names = [n for n in models if "easy_hard" in models[n]]
        x = np.arange(len(names))
        for ax, key in zip(axes, ("force_rate", "force_jerk")):
            ax.bar(x - 0.2, [models[n]["easy_hard"]["easy"][key] for n in names], 0.4,
                   label="easy")
            ax.bar(x + 0.2, [models[n]["easy_hard"]["hard"][key] for n in names], 0.4,
                   label="hard")
            ax.set_xticks(x, names, rotation=30, fontsize=7)
            ax.set_ylabel(f"mean |{key.replace('_', ' ')}| "
                          f"({'N/step' if key == 'force_rate' else 'N/step^2'})")
        axes[0].legend()

    paths.append(save_figure(out / "force_dynamics.png", draw_dyn, ncols=2, size=(11, 4)))
    return paths


ALL = [snr_vs_threshold, cell_edge, mcs_all, burst_error, network_capacity]


def draw_all(res: dict, out: Path) -> list[Path]:
    paths = []
    for f in ALL:
        key = {"snr_vs_threshold": "min_snr", "cell_edge": "coverage", "mcs_all": "mcs",
               "burst_error": "burst", "network_capacity": "capacity"}[f.__name__]
        if key in res:
            paths.append(f(res, out))
    if "model_table" in res:
        paths.extend(model_figures(res, out))
    return paths
