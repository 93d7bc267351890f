"""Training recipes and the choices a training run makes (output, base): the values
``TrainConfig`` draws on (docs/estimators.md, "Training")."""

from __future__ import annotations

from typing import Any

# what a learned model's output means (xhap.estimators.base.Normalized)
OUTPUTS = ("absolute", "delta")
# what a delta output is added to: the last force ("zoh"), a fitted ridge ("ridge"), nothing
# (an absolute output, "none"); "auto": the better of ridge and zoh on the selection split
BASES = ("auto", "none", "zoh", "ridge")

# Named training recipes (docs/estimators.md has the ablation behind "tuned"). A recipe sets
# these TrainConfig keys; keys given beside it in a config file (or a --set) override it.
RECIPES: dict[str, dict[str, Any]] = {
    # the paper's Sec. V-A: composite loss 0.5/0.5, tau 0.01, StepLR 10/0.5, linear scheduled
    # teacher forcing, absolute-force output (Eq. 26); the unstated E, H, batch, lr and windows
    # per epoch as this project first chose them
    "paper": {"epochs": 20, "batch_size": 128, "lr": 3e-3, "lr_step": 10, "lr_gamma": 0.5,
              "horizon": 2, "windows_per_epoch": 50_000, "lambda_mse": 0.5,
              "lambda_rel": 0.5, "tau": 0.01, "output": "absolute", "base": "auto",
              "horizon_decay": 1.0, "ema": 0.0},
    # the shipped weights' recipe: the best one-step model measured on the selection split at
    # equal CPU time (row H of the ablation in docs/estimators.md): the paper's optimiser and
    # schedule, MSE loss, the change from the last force as the output, one-step targets
    "shipped": {"epochs": 20, "batch_size": 128, "lr": 3e-3, "lr_step": 10, "lr_gamma": 0.5,
                "horizon": 1, "horizon_decay": 1.0, "windows_per_epoch": 60_000,
                "lambda_mse": 1.0, "lambda_rel": 0.0, "tau": 0.01, "output": "delta",
                "base": "zoh", "ema": 0.0},
    # "shipped" reaching its weights' selection MSE sooner on the virtual world (xhap 145 s
    # against 199 s on the same two threads; not on the robot world; docs/benchmarks.md,
    # "Training"): the rate halved every 5 epochs instead of 10, and the weights' moving
    # average (decay 0.998 per step: a time constant of 500 steps, about one epoch of 469)
    # scored and kept
    "fast": {"epochs": 20, "batch_size": 128, "lr": 3e-3, "lr_step": 5, "lr_gamma": 0.5,
             "horizon": 1, "horizon_decay": 1.0, "windows_per_epoch": 60_000,
             "lambda_mse": 1.0, "lambda_rel": 0.0, "tau": 0.01, "output": "delta",
             "base": "zoh", "ema": 0.998},
    # the default (docs/estimators.md, "A user's few recordings"): "shipped" as a correction
    # on the better classical receiver, trained on free-running rollouts of 10 steps weighted
    # 0.7^(h-1): the tail of the link's bursts (at 15 dB mean SNR, P(B >= 10) / P(B >= 5) =
    # 0.15 = 0.68^5)
    "tuned": {"epochs": 20, "batch_size": 128, "lr": 3e-3, "lr_step": 10, "lr_gamma": 0.5,
              "horizon": 10, "horizon_decay": 0.7, "windows_per_epoch": 20_000,
              "lambda_mse": 1.0, "lambda_rel": 0.0, "tau": 0.01, "output": "delta",
              "base": "auto", "ema": 0.0},
}


# ``xhap reproduce --quick``: the experiments shrunk to about two minutes
QUICK = {
    "experiments.steps": 100_000, "experiments.seeds": 2, "experiments.sweep_steps": 50_000,
    "restoration.min_snr": [0.05, 0.1, 0.2], "experiments.tol_db": 0.1,
    "restoration.mcs": [0.05, 0.1, 0.2, 0.5],
    "experiments.burst_lengths": [1, 2, 4, 8], "experiments.capacity_drops": 5,
    "experiments.capacity_bandwidths_mhz": [5.0, 10.0, 20.0],
    "experiments.capacity_radii_m": [250.0, 600.0, 1000.0],
    "experiments.stream_samples": 20_000, "experiments.latency_calls": 500,
    "experiments.horizon_stride": 500,
    "experiments.train_budget_min": 0.25, "codec.samples": 1500,
    "codec.k_grid": [0.05, 0.1, 0.2],
    "loop.duration_s": 8.0, "loop.seeds": 1, "loop.activities": ["dyn_push"],
    "loop.snr_below_db": [3.0], "loop.delays_ms": [5.0, 20.0],
}
