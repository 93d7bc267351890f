"""Data augmentation that respects the worlds' physics.

``mirror``: each training window is seen in a frame turned by a random symmetry of the
horizontal plane, one of the 8 of the square (x and y swapped or not, each sign flipped or not),
applied alike to the force (window and targets) and to the operator's position and velocity.
The same scene turned about the vertical axis, or mirrored through a vertical plane, obeys the
same contact and friction laws, so the pair (operator motion, force) stays one the world could
produce; the vertical axis is kept, since gravity (the box's weight, a tap's approach) is not
symmetric under a flip of z. What it does not cover: a receiver's fitted base (ridge, fitted on
the untransformed windows, is not equivariant: the correction then learns ridge's asymmetry
too), and force scale or time reversal, which change the physics (a stiffer environment moves
the hand differently; friction and damping are not reversible).
"""

from __future__ import annotations

import numpy as np

AUGMENTS = ("none", "mirror")


def mirror(xt: np.ndarray, xo: np.ndarray, y: np.ndarray, rng: np.random.Generator):
    """(xt, xo, y) with each row turned by its own random symmetry of the horizontal plane:
    force windows xt [B, L, 3], operator windows xo [B, L', 6] (position m, velocity m/s),
    targets y [B, H, 3]. New arrays; the draws come from ``rng`` (3 per row)."""
    B = xt.shape[0]
    swap = rng.random(B) < 0.5
    sign = np.where(rng.random((B, 2)) < 0.5, -1.0, 1.0).astype(xt.dtype)

    def turn(a: np.ndarray, cols: slice) -> np.ndarray:
        a = np.array(a)
        xy = a[..., cols]
        xy = np.where(swap[:, None, None], xy[..., ::-1], xy) * sign[:, None, :]
        a[..., cols] = xy
        return a

    xo2 = turn(turn(xo, slice(0, 2)), slice(3, 5))
    return turn(xt, slice(0, 2)), xo2, turn(y, slice(0, 2))
