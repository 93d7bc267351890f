"""``xhap config show``: every parameter with its default (or the loaded file's value)."""

from __future__ import annotations

from .common import add_config_arg


def register(sub) -> None:
    cfg = sub.add_parser("config", help="show the configuration")
    csub = cfg.add_subparsers(dest="config_cmd", required=True, metavar="{show}")
    p = csub.add_parser("show", help="print every parameter as TOML")
    add_config_arg(p)
    p.set_defaults(func=run_show)


def run_show(args) -> int:
    from ..config import load

    print(load(args.config).to_toml(), end="")
    return 0
