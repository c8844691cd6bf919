"""Planar angles: the one wrapping function that nav's controller and localiser share."""

from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """Wrap an angle (radians) into (-pi, pi].

    ``fmod`` is exact, so the result stays in the half-open range even at odd multiples of pi
    (``atan2(sin a, cos a)`` returns -pi for some of them).
    """
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi
