"""Entry point of the ``xhap`` command."""

from __future__ import annotations

import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

from ..errors import XhapError
from ..io import cache_home, write_text
from . import (
    codec_cmd,
    config_cmd,
    coverage_cmd,
    data_cmd,
    link_cmd,
    loop_cmd,
    model_cmd,
    realtime_cmd,
    reproduce_cmd,
    teleop_cmd,
)
from .common import Parser, fail

COMMANDS = [reproduce_cmd, data_cmd, model_cmd, link_cmd, coverage_cmd, realtime_cmd,
            teleop_cmd, loop_cmd, codec_cmd, config_cmd]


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
    # Exit codes: 0 done, 2 bad input (one "error:" line), 130 interrupted (outputs are written
    # atomically, so nothing is half-written), 1 an internal error (one line naming the log
    # file that holds the traceback).
    try:
        return int(args.func(args) or 0)
    except XhapError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        print("xhap: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        return fail(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
    except Exception as exc:                      # a bug of ours: say where the traceback is
        log = crash_log(traceback.format_exc())
        what = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        print(f"xhap: internal error: {what} (traceback in {log}; please report it)",
              file=sys.stderr)
        return 1


def crash_log(text: str) -> Path:
    """Write a traceback to ``<cache>/logs/crash-<time>-<pid>.log`` (the system's temporary
    folder when the cache is not writable); returns its path."""
    name = f"crash-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
    for folder in (cache_home() / "logs", Path(tempfile.gettempdir())):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            return write_text(folder / name, text)
        except OSError:
            continue
    return Path(os.devnull)


if __name__ == "__main__":
    sys.exit(main())
