"""The one exception type that the CLI turns into a single error line and exit code 2."""


class XhapError(Exception):
    """Bad input or an unrecoverable user-facing condition (never a programming bug)."""


class ConfigError(XhapError):
    """A configuration value is missing, of the wrong type, or out of range.

    ``key`` is the dotted path of the offending entry (for instance ``link.rho``).
    """

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"config key '{key}': {message}")


def warn(message: str) -> None:
    """One warning line on stderr (the CLI's and the report runner's)."""
    import sys

    print(f"xhap: warning: {message}", file=sys.stderr)
