"""The reproduction report: figures, tables and the paper's numbers beside ours."""

from .html import write_report

__all__ = ["write_report"]
