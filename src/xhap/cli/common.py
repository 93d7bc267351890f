"""Helpers shared by the CLI commands: one-line errors, config overrides, output."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..config import Config, load
from ..errors import XhapError, warn


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2, and reads ``-inf``,
    ``-1e300`` and ``-.5`` as values of an option (argparse's own rule knows only ``-3`` and
    ``-3.5``, and took ``--snr-db -inf`` for a missing value)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        import re

        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def finite(name: str, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False):
    """A float option that must be finite (and within [lo, hi]; ``lo_open``: > lo)."""
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise argparse.ArgumentTypeError(f"{name} must be {'>' if lo_open else '>='} "
                                             f"{lo:g}, got {text}")
        if hi is not None and v > hi:
            raise argparse.ArgumentTypeError(f"{name} must be <= {hi:g}, got {text}")
        return v

    return conv


SNR_DB = (-100.0, 200.0)     # the range an SNR option accepts (dB)


def positive_int(name: str, allow_zero: bool = False):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            try:                    # 1e9: an integer in exponent notation
                f = float(text)
            except ValueError:
                f = float("nan")
            if not (f == f and abs(f) < 1e18 and f == int(f)):
                raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") \
                    from None
            v = int(f)
        if v < 0 or (v == 0 and not allow_zero):
            kind = "non-negative" if allow_zero else "positive"
            raise argparse.ArgumentTypeError(f"{name} must be {kind}, got {v}")
        return v

    return conv


def add_config_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML config file (defaults: xhap config show)")


def add_data_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", metavar="PATH", help="a dataset folder or dataset.toml (default: "
                   "data.source, else the built-in simulated dataset; docs/data.md)")
    add_world_arg(p)


def add_world_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", choices=["virtual", "robot"],
                   help="the built-in world (data.world; default virtual): rendered forces, or "
                        "a robot follower with a force sensor (docs/data.md)")


def data_override(args) -> dict:
    """``data.source`` (absolute, for worker processes too) and ``data.world`` from
    ``--data`` and ``--world``."""
    from pathlib import Path

    out = {}
    d = getattr(args, "data", None)
    if d:
        out["data.source"] = str(Path(d).expanduser().resolve())
    if getattr(args, "world", None):
        out["data.world"] = args.world
    return out


def add_json_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def config_from(args, **overrides) -> Config:
    """Load ``--config`` and apply the CLI overrides that are not None (validated)."""
    from .. import compute

    cfg = load(getattr(args, "config", None))
    if getattr(args, "compute_device", None) is not None:
        overrides = {**overrides, "compute.device": args.compute_device}
    if getattr(args, "no_cache", False):
        overrides = {**overrides, "compute.cache": False}
    changes = {k: v for k, v in overrides.items() if v is not None}
    cfg = cfg.replace(**changes) if changes else cfg
    from ..link import check_components

    check_components(cfg.link)   # the named link components exist, before any work
    compute.use(cfg.compute.device, cfg.compute.threads)
    return cfg


def add_no_cache_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-cache", action="store_true",
                   help="compute everything afresh (compute.cache = false): no score or "
                        "experiment point is read from or written to the caches "
                        "(xhap.score_cache, xhap.experiments.point_cache)")


def add_device_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--device", dest="compute_device", choices=["auto", "cpu", "cuda", "mps"],
                   help="where torch runs (compute.device; default auto: CUDA when torch sees "
                        "one, else MPS, else the CPU)")


def emit(args, obj, table_rows: list[tuple[str, object]] | None = None) -> None:
    if getattr(args, "json", False) or table_rows is None:
        print(json.dumps(obj, indent=2))
        return
    width = max(len(k) for k, _ in table_rows)
    for k, v in table_rows:
        print(f"{k:<{width}}  {_fmt(v)}")


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return printable(str(v))


def printable(text: str) -> str:
    """``text`` with control characters escaped (a newline in a file name would otherwise
    split a table row or an error line in two)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def fail(message: str) -> int:
    print(f"xhap: error: {printable(message)}", file=sys.stderr)
    return 2


__all__ = ["Parser", "printable", "finite", "positive_int", "add_config_arg", "add_json_arg",
           "config_from", "emit", "fail", "warn", "add_data_arg", "data_override", "XhapError"]
