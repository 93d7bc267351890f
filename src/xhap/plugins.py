"""Components from other installed packages, through entry points.

A package adds a component by naming it in its metadata, one entry point per component::

    [project.entry-points."xhap.receivers"]
    half = "my_package.receivers:Half"          # a xhap.api.Receiver subclass (or a Spec)

    [project.entry-points."xhap.loss_models"]
    every-tenth = "my_package.losses:EveryTenth"   # a xhap.api.LossModel subclass

The groups: ``xhap.receivers``, ``xhap.loss_models``, ``xhap.fec_models`` and
``xhap.experiments`` (an :class:`xhap.api.Experiment` with its ``run`` and typed result, which
``xhap reproduce`` and ``xhap experiment NAME`` run like the built-in ones). The entry point's
name is the component's name (what a config key or ``--models`` names). Entry points are read
the first time a registry of that kind is asked for a name, not at import: a command that never
looks up a loss model never imports a loss-model plugin. A plugin that fails to load, or whose
name is already taken, is reported in one warning line and left out; the rest load.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from .errors import warn

GROUPS = ("xhap.receivers", "xhap.loss_models", "xhap.fec_models", "xhap.experiments")


def load(group: str) -> list[tuple[str, object]]:
    """(name, the loaded object) of every entry point of ``group`` that loads; one warning
    line for each that does not (its name, package and the error), which is left out."""
    out = []
    for ep in sorted(entry_points(group=group), key=lambda e: e.name):
        try:
            out.append((ep.name, ep.load()))
        except Exception as exc:            # a broken plugin must not break the rest
            pkg = getattr(ep.dist, "name", None) or ep.value
            warn(f"plugin {ep.name!r} ({group}, from {pkg}) could not be loaded: "
                 f"{type(exc).__name__}: {exc}; left out")
    return out
