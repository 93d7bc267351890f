"""The trace figures of Table II's section, drawn from a :class:`ModelTableResult`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import save_figure
from ..report.figures import color

ROLLING_SAMPLES = 5000
FIGURE_ACTIVITIES = ("dyn_push", "rb_push_hold")


def _excerpt_figures(ex: dict, out: Path) -> list[Path]:
    t = np.arange(len(ex["truth"])) / 1000.0

    def draw_est(ax):
        ax.plot(t, ex["truth"], "k", lw=1.5, label="truth")
        for n, y in ex["models"].items():
            ax.plot(t, y, lw=0.8, color=color(n), label=n)
        ax.set_xlabel("time in excerpt (s)")
        ax.set_ylabel("|force| (N)")
        ax.set_title("Dyn. Push: one-step estimates vs truth")
        ax.legend(fontsize=7)

    paths = [save_figure(out / "estimated_vs_truth.png", draw_est, size=(9, 4))]
    if "xhap_hard" in ex:
        def draw_eh(ax):
            ax.plot(t, ex["truth"], "k", lw=1.2, label="truth")
            ax.plot(t, ex["models"]["xhap"], color=color("xhap"), lw=0.8, label="xhap")
            ax.fill_between(t, 0, 1, where=np.asarray(ex["xhap_hard"]), color="C1",
                            alpha=0.25, transform=ax.get_xaxis_transform(),
                            label="hard (xhap's worst tenth)")
            ax.set_xlabel("time in excerpt (s)")
            ax.set_ylabel("|force| (N)")
            ax.legend(fontsize=7)

        paths.append(save_figure(out / "easy_hard.png", draw_eh, size=(9, 4)))
    return paths


def draw_all(res, out: Path) -> list[Path]:
    models = res.figure_data
    paths = _excerpt_figures(res.excerpt, out) if res.excerpt else []

    def draw_mse(ax):
        names = [n for n in models if "mse_dyn_push" in models[n]]
        ax.bar(names, [models[n]["mse_dyn_push"] for n in names],
               color=[color(n) for n in names])
        ax.set_yscale("log")
        ax.set_ylabel("MSE on Dyn. Push (N^2)")

    paths.append(save_figure(out / "mse_models.png", draw_mse, size=(7, 4)))

    def draw_roll(axes):
        for ax, a in zip(axes, FIGURE_ACTIVITIES):
            for n, f in models.items():
                if a in f:
                    r = f[a]["rolling_mse"]
                    ax.semilogy(np.arange(len(r)) * res.rolling_step_s, r, color=color(n),
                                label=n)
            ax.set_title(f"{a}: rolling MSE ({ROLLING_SAMPLES} samples)")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("MSE (N^2)")
        axes[0].legend(fontsize=7)

    paths.append(save_figure(out / "rolling_mse.png", draw_roll, ncols=2, size=(11, 4)))

    def draw_curve(axes):
        for ax, a in zip(axes, FIGURE_ACTIVITIES):
            for n, f in models.items():
                if a in f:
                    ax.plot(res.curve_thresholds, np.asarray(f[a]["restoration_curve"]) * 100,
                            color=color(n), label=n)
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
    hz = {n: f["horizon"] for n, f in models.items() if "horizon" in f}
    if hz:
        def draw_horizon(axes):
            for ax, key, T in zip(axes, ("restoration_005", "mse"), ("0.05 N", "")):
                for n, h in hz.items():
                    y = np.asarray(h[key]) * (100 if key != "mse" else 1)
                    ax.plot(h["steps"], y, marker="o", ms=3, color=color(n), label=n)
                ax.set_xscale("log")
                ax.set_xlabel("steps since the last received packet")
                ax.set_ylabel(f"restored at {T} (%)" if key != "mse" else "MSE (N^2)")
                if key == "mse":
                    ax.set_yscale("log")
            axes[0].legend(fontsize=7)
            axes[0].set_title("during a burst (autoregressive, Algorithm 2)")

        paths.append(save_figure(out / "horizon.png", draw_horizon, ncols=2, size=(11, 4)))
    return paths
