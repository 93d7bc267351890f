"""xhap: haptic packet-loss restoration for the Tactile Internet.

Data flow, as the sub-packages are laid out:
traces -> windows -> estimators -> restoration -> link model -> experiments -> report.

The modules are importable on their own; the CLI (``xhap ...``) is a thin layer over them.
"""

__version__ = "0.1.0"
