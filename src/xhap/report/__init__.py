"""The reproduction report: the page, the HTML pieces the sections share, comparative phrases
computed from the numbers, and the paper's numbers (:mod:`.paper`)."""

from .html import write_report

__all__ = ["write_report"]
