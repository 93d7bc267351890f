"""Entry point of the ``xhap`` command."""

from __future__ import annotations

import sys

from ..errors import XhapError
from . import (
    codec_cmd,
    config_cmd,
    coverage_cmd,
    data_cmd,
    link_cmd,
    model_cmd,
    realtime_cmd,
    reproduce_cmd,
    teleop_cmd,
)
from .common import Parser, fail

COMMANDS = [reproduce_cmd, data_cmd, model_cmd, link_cmd, coverage_cmd, realtime_cmd,
            teleop_cmd, codec_cmd, config_cmd]


def build_parser() -> Parser:
    parser = Parser(prog="xhap", description="Haptic packet-loss restoration toolkit "
                    "(xHAP paper reproduction).")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"xhap {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for mod in COMMANDS:
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except XhapError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        return fail("interrupted")
    except OSError as exc:
        return fail(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))


if __name__ == "__main__":
    sys.exit(main())
