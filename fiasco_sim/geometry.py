"""Plane geometry shared by the world, the simulator and navigation (no MuJoCo)."""

from __future__ import annotations

import math


def wrap_angle(angle: float) -> float:
    """``angle`` (radians) wrapped to ``[-pi, pi)``; exact, so an angle already in range is
    unchanged."""
    wrapped = math.remainder(angle, 2 * math.pi)
    return -math.pi if wrapped == math.pi else wrapped
