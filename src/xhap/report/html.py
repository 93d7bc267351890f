"""report.html: every table and figure, with the paper's number beside each of ours and one
sentence on each difference. Figures are embedded (base64), so the file stands alone.

The sections themselves live with their experiments (``Result.section``); this module holds the
HTML pieces they share and assembles the page.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

from ..io import write_text

WHY_DATA = ("our traces are simulated (docs/data.md) and each model trained for at most 30 "
            "minutes on 2 CPU cores, so absolute accuracies are not comparable with the "
            "paper's Phantom Omni recordings; compare the rankings")


def esc(text) -> str:
    return html.escape(str(text))


def img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<figure><img src="data:image/png;base64,{data}" alt="{path.stem}">' \
           f"<figcaption>{html.escape(path.stem)}</figcaption></figure>"


def table(header, rows) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def section(title, *parts) -> str:
    return f"<section><h2>{html.escape(title)}</h2>{''.join(parts)}</section>"


def para(text) -> str:
    return f"<p>{text}</p>"


CSS = """body{font-family:sans-serif;max-width:1150px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:13px}td,th{border:1px solid #bbb;
padding:3px 7px;text-align:right}th{background:#eee}.p{color:#777;font-size:11px}
figure{margin:1em 0}img{max-width:100%}figcaption{color:#555;font-size:12px}"""


def write_report(results, ctx, out: str | Path, versions: dict | None = None,
                 intro: str = "", subject: str = "") -> Path:
    """Draw every result's figures into ``out`` and write ``out/report.html``: one section per
    result (in the order given), each followed by its figures."""
    out = Path(out)
    parts = []
    for r in results:
        figs = r.figures(out)
        parts.append(r.section(ctx) + "".join(img(p) for p in figs))
    title = "xhap reproduction report" + (f": {esc(subject)}" if subject else "")
    head = (f"<h1>{title}</h1><p>xHAP (Kokkinis, Iosifidis, Zhang): every "
            f"table and figure, ours beside the paper's. Mode: "
            f"{'quick' if ctx.quick else 'full'}; {esc(versions or {})}. Paper "
            f"mode restores a loss only if its error is within T_thr (an oracle rule); "
            f"deployable mode always pushes the estimate.</p>{intro}")
    doc = (f"<!doctype html><html><head><meta charset=utf-8><title>xhap report</title>"
           f"<style>{CSS}</style></head><body>{head}{''.join(parts)}</body></html>")
    return write_text(out / "report.html", doc)
