"""Fixed-rate events on the simulated clock: event k of a period ``p`` is due at ``k * p`` s.

The simulated clock is a sum of physics steps, so it drifts from exact multiples of a period (by
~1e-9 s over an hour of 0.02-s steps). :func:`grid_index` absorbs that drift with one tolerance,
in periods; a caller tests "due" and finds the next event's index with this one rule (two
tolerances, one in seconds and one in periods, once let a look fall due twice).
"""

from __future__ import annotations

import math

#: how close (in periods) the clock must come to an event's grid time for the event to be due
GRID_TOLERANCE = 1e-6


def grid_index(now: float, period: float) -> int:
    """The index of the last grid time at or before ``now`` (within the clock's drift)."""
    return int(math.floor(now / period + GRID_TOLERANCE))
