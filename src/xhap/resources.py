"""What a command may take of the machine, checked before its work starts.

Every size a user gives (``--packets``, ``--calls``, a trace file's size, the windows of an
evaluation) is turned into the memory the command will hold for it, and compared here with
``XHAP_MAX_MEMORY`` (bytes, or with a suffix: ``512M``, ``8G``; default half of this machine's
RAM). Above it the command refuses with one line (exit 2) instead of swapping or being killed
an hour later. Sizes that are streamed (``xhap link plr --steps``: a chunk at a time) do not
pass through here; their bound is time, checked where they are read.
"""

from __future__ import annotations

import os

from .errors import XhapError

ENV = "XHAP_MAX_MEMORY"
_SUFFIX = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def physical_memory() -> int:
    """This machine's RAM in bytes (8 GiB where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 8 * 2**30


def parse_size(text: str) -> int:
    """``"512M"`` -> 536870912; a plain number is bytes; suffixes k/M/G/T (binary), an
    optional trailing ``B`` or ``iB``."""
    t = text.strip().lower().removesuffix("ib").removesuffix("b")
    unit = t[-1] if t and t[-1] in "kmgt" else ""
    num = t[: len(t) - len(unit)].strip()
    try:
        v = float(num) * _SUFFIX[unit]
    except ValueError:
        raise XhapError(f"{ENV}={text!r} is not a size (bytes, or a number with k, M, G, "
                        f"T)") from None
    if not (v > 0 and v < 2**63):
        raise XhapError(f"{ENV}={text!r} must be a positive size")
    return int(v)


def memory_limit() -> int:
    """The bytes one command may hold: ``XHAP_MAX_MEMORY``, else half the RAM."""
    text = os.environ.get(ENV, "").strip()
    return parse_size(text) if text else physical_memory() // 2


def human(n: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:,.1f} {unit}"
    return f"{n:,.0f} B"


def require_memory(nbytes: float, what: str, hint: str = "") -> None:
    """Refuse (one :class:`XhapError` line) when ``what`` needs more than the limit.

    ``nbytes`` is the command's own estimate of what it will hold; ``hint`` says how to ask
    for less."""
    limit = memory_limit()
    if nbytes > limit:
        raise XhapError(f"{what} needs about {human(nbytes)} of memory, more than the "
                        f"{human(limit)} allowed ({ENV}; default half this machine's RAM)"
                        + (f": {hint}" if hint else ""))
