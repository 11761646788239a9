"""ACS potential field (DESIGN.md §3.5): item point sources, obstacle repulsion, escape.

Item i at pᵢ, at distance dᵢ ≤ d_far, adds a force of magnitude |fᵢ|/dᵢ along the line to
the robot: towards the item when fᵢ < 0 (attractive), away from it when fᵢ > 0. fᵢ is the
per-quartile value of the item's class in a named force table, the quartiles coming from an
ACS ordering of the classes. Range-scan obstacles add a short-range repulsion. Everything is
vectorised and finite everywhere: distances are clamped to ``EPS_DISTANCE`` and a source at
the robot's own position (no direction) contributes nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from fiasco_sim.arrays import Vector
from fiasco_sim.errors import FiascoError
from fiasco_sim.geometry import wrap_angle
from fiasco_sim.navigation.kernels import (
    force_lookup_kernel,
    item_force_kernel,
    obstacle_force_kernel,
)

if TYPE_CHECKING:
    from fiasco_sim.navigation.path_following import PathFollower

#: Per-quartile force values (Q1 = most wanted classes). Exactly DESIGN.md §3.5; negative
#: attracts, positive repels. The published code's 0/0/−10/−20 is a defect, not a table here.
FORCE_TABLES: dict[str, tuple[float, float, float, float]] = {
    "attract_repulse": (-20.0, -10.0, 10.0, 20.0),
    "attract_ignore": (-20.0, -10.0, 0.0, 0.0),
    "mod1": (-20.0, -10.0, 5.0, 5.0),
    "mod2": (-20.0, -10.0, -5.0, -5.0),
    "mod3": (-20.0, -10.0, -10.0, -10.0),
    "attract_only": (-20.0, -20.0, -20.0, -20.0),
}

#: Smallest distance used in 1/d terms (m): an item at the robot gives a bounded force.
EPS_DISTANCE = 1e-3


def force_table(name: str) -> tuple[float, float, float, float]:
    """The named table's (Q1, Q2, Q3, Q4) values; an unknown name is a one-line error."""
    try:
        return FORCE_TABLES[name]
    except KeyError:
        raise FiascoError(
            f"unknown force table {name!r} (known: {', '.join(FORCE_TABLES)})"
        ) from None


def quartile_of_rank(n_classes: int) -> np.ndarray:
    """Quartile index (0..3) of each rank 0..n-1, split like ``np.array_split(ranks, 4)``.

    When n is not divisible by 4 the first ``n % 4`` quartiles get one class more; e.g. for
    41 classes the sizes are 11/10/10/10, so the middle class (rank 20) is in Q2; for 81 they
    are 21/20/20/20 and the middle class (rank 40) is again the last of Q2. With fewer than 4
    classes, ranks fill Q1, Q2, Q3 in order.
    """
    if n_classes < 0:
        raise FiascoError(f"number of classes must be non-negative, got {n_classes}")
    quartile = np.empty(n_classes, dtype=np.int64)
    for q, ranks in enumerate(np.array_split(np.arange(n_classes), 4)):
        quartile[ranks] = q
    return quartile


def quartile_forces(
    ordering: Sequence[int] | np.ndarray, table: str | Sequence[float]
) -> dict[int, float]:
    """Map each class of an ACS ``ordering`` (most wanted first) to its quartile force value."""
    values = force_table(table) if isinstance(table, str) else tuple(float(v) for v in table)
    if len(values) != 4:
        raise FiascoError(f"a force table needs 4 values (Q1..Q4), got {len(values)}")
    order = np.asarray(ordering).ravel()
    if order.size and not np.issubdtype(order.dtype, np.integer):
        raise FiascoError(f"class ordering must hold integer class ids, got dtype {order.dtype}")
    if len(np.unique(order)) != order.size:
        raise FiascoError("class ordering lists a class more than once")
    quartile = quartile_of_rank(order.size)
    return {int(c): values[q] for c, q in zip(order, quartile, strict=True)}


class ForceLookup:
    """Class id → force value, sorted once so that each control step's lookup is vectorised."""

    def __init__(self, forces: Mapping[int, float]) -> None:
        keys = np.fromiter(forces.keys(), dtype=np.int64, count=len(forces))
        vals = np.fromiter(forces.values(), dtype=np.float64, count=len(forces))
        order = np.argsort(keys)
        self._keys, self._vals = keys[order], vals[order]

    def __call__(self, classes: np.ndarray, default: float = 0.0) -> np.ndarray:
        """Force value of each class id (ids without a force get ``default``)."""
        classes = np.asarray(classes).ravel().astype(np.int64)
        return force_lookup_kernel(self._keys, self._vals, classes, float(default))


def class_force_values(
    classes: np.ndarray, forces: Mapping[int, float], default: float = 0.0
) -> np.ndarray:
    """Force value of each item from its class id (classes not in ``forces`` get ``default``)."""
    return ForceLookup(forces)(classes, default)


def item_force(
    position: np.ndarray, item_positions: np.ndarray, item_values: np.ndarray, d_far: float
) -> np.ndarray:
    """Sum of the item sources' forces on a robot at ``position`` (2-vector, world frame)."""
    pos = np.asarray(position, dtype=np.float64)[:2]
    pts = np.asarray(item_positions, dtype=np.float64).reshape(-1, 2)
    values = np.asarray(item_values, dtype=np.float64).ravel()
    if pts.shape[0] != values.shape[0]:
        raise FiascoError(f"{pts.shape[0]} item positions but {values.shape[0]} force values")
    if pts.shape[0] == 0:
        return np.zeros(2)
    return item_force_kernel(
        float(pos[0]),
        float(pos[1]),
        np.ascontiguousarray(pts),
        np.ascontiguousarray(values),
        float(d_far),
        EPS_DISTANCE,
    )


def obstacle_force(
    yaw: float,
    distances: np.ndarray,
    angles: np.ndarray,
    gain: float,
    influence: float,
    offset: float = 0.0,
) -> np.ndarray:
    """Short-range repulsion from range-scan hits (world frame).

    A beam whose clearance c = distance − ``offset`` is below ``influence`` pushes away from
    its hit point with ``gain · (1/c − 1/influence) · Δθ``, where Δθ is the angular spacing per
    beam, so the total does not depend on how many beams the scanner has. Invalid readings
    (NaN, inf, ≤ 0) are ignored; clearances are clamped to ``EPS_DISTANCE``.
    """
    d = np.asarray(distances, dtype=np.float64).ravel()
    a = np.asarray(angles, dtype=np.float64).ravel()
    if d.shape != a.shape:
        raise FiascoError(f"range scan has {d.size} distances but {a.size} angles")
    if d.size == 0 or gain == 0.0:
        return np.zeros(2)
    return obstacle_force_kernel(
        float(yaw),
        np.ascontiguousarray(d),
        np.ascontiguousarray(a),
        float(gain),
        float(influence),
        float(offset),
        EPS_DISTANCE,
    )


class EscapePhase(StrEnum):
    """What the local-minimum escape is doing (a ``str``: ``EscapePhase.IDLE == "idle"``)."""

    IDLE = "idle"
    RETURNING = "returning"  # back to the anchor (the start point)
    HEADING_OUT = "heading_out"  # out in a new direction


@dataclass
class EscapeState:
    """What the local-minimum escape is doing (:class:`EscapePhase`) and where it started."""

    phase: EscapePhase = EscapePhase.IDLE
    anchor: np.ndarray | None = None
    anchor_time: float = 0.0
    stuck_at: np.ndarray | None = None
    came_from: float | None = None
    heading: float | None = None
    phase_start: float = 0.0
    count: int = 0


#: Plans a world path (n, 2) from a start to (near) a goal, or returns None.
EscapePlanner = Callable[[np.ndarray, np.ndarray], "np.ndarray | None"]


class LocalMinimumEscape:
    """Detects a local minimum and drives the escape manoeuvre (DESIGN.md §3.5).

    Time is counted while the robot stays within ``radius`` of an anchor point (the anchor
    moves to the robot whenever it leaves that disc). Past ``limit`` seconds the robot
    returns to the start point, then heads out for ``out_time`` seconds in a random direction
    at least ``exclusion`` radians away from the direction in which it had left the start
    towards the minimum. Draws only from the generator it was given.

    With ``retreat`` > 0 the return leg does not go all the way back to the start but to the
    point of the robot's own trail ``retreat`` metres (along the trail) before the minimum —
    back out the way it came, as far as needed to leave the minimum's basin — and heading out
    starts from there: the same manoeuvre, short (the paper's return home was a teleport).

    With a ``planner`` (the navigator's A* on its map) both legs follow planned paths instead
    of straight lines, so walls and building corners between the minimum and the start do not
    trap the return: the return follows a path to the start, and heading out follows a path
    to (the free point nearest) ``start + out_distance · (cos h, sin h)``, ending at its end or
    after a length-based timeout. Where the planner finds no path the leg is the straight line.
    """

    def __init__(
        self,
        radius: float,
        limit: float,
        out_time: float,
        exclusion: float,
        rng: np.random.Generator,
        return_timeout: float = 60.0,
        planner: EscapePlanner | None = None,
        out_distance: float = 0.0,
        speed: float = 0.5,
        lookahead: float = 0.35,
        retreat: float = 0.0,
    ) -> None:
        self.radius = float(radius)
        self.retreat = float(retreat)
        self.limit = float(limit)
        self.out_time = float(out_time)
        self.exclusion = float(exclusion)
        self.return_timeout = float(return_timeout)
        self.rng = rng
        self.planner = planner
        self.out_distance = float(out_distance)
        self.speed = float(speed)
        self.lookahead = float(lookahead)
        self.start = np.zeros(2)
        self.state = EscapeState()
        self.path: np.ndarray | None = None
        self._follower: PathFollower | None = None
        self._deadline = math.inf

    def reset(self, start: np.ndarray, time: float = 0.0) -> None:
        """Forget everything; ``start`` is the point escapes return to."""
        self.start = np.asarray(start, dtype=np.float64)[:2].copy()
        self.home = self.start.copy()  # where the current escape returns to
        self.state = EscapeState(anchor=self.start.copy(), anchor_time=float(time))
        self._trail: list[np.ndarray] = [self.start.copy()]
        self._clear_path()

    def restart(self, anchor: Vector, time: float) -> None:
        """Forget the current escape (as :meth:`reset` to the same start) and count the time in
        a minimum from ``anchor`` on: a leg driven by something else (the hybrid mode's path)
        has just ended there."""
        self.reset(self.start, time)
        self.state.anchor = np.asarray(anchor, dtype=np.float64)[:2].copy()

    @property
    def phase(self) -> EscapePhase:
        """What the escape is doing now."""
        return self.state.phase

    @property
    def count(self) -> int:
        """Escapes started since the last :meth:`reset`."""
        return self.state.count

    def in_minimum(self, position: Vector, time: float) -> bool:
        """True if no escape runs but one is due: the robot has stayed within ``radius`` of
        the anchor for ``limit`` seconds (the next :meth:`update` would start an escape)."""
        st = self.state
        pos = np.asarray(position, dtype=np.float64)[:2]
        return (
            st.phase == EscapePhase.IDLE
            and st.anchor is not None
            and float(np.hypot(*(pos - st.anchor))) <= self.radius
            and time - st.anchor_time >= self.limit
        )

    def _trail_point(self, pos: np.ndarray) -> np.ndarray:
        """The trail point ``retreat`` metres (along the trail) back from ``pos``; the start if
        the trail is shorter."""
        walked, prev = 0.0, pos
        for p in reversed(self._trail):
            walked += float(np.hypot(*(p - prev)))
            prev = p
            if walked >= self.retreat:
                return p.copy()
        return self.start.copy()

    def _clear_path(self) -> None:
        self.path, self._follower, self._deadline = None, None, math.inf

    def _new_heading(self, came_from: float | None) -> float:
        if came_from is None:
            return float(self.rng.uniform(-math.pi, math.pi))
        width = 2.0 * math.pi - 2.0 * self.exclusion
        return float(wrap_angle(came_from + self.exclusion + self.rng.uniform(0.0, width)))

    def _plan_leg(self, pos: np.ndarray, goal: np.ndarray, time: float, min_time: float) -> None:
        """Plan pos → goal with the planner (if any); the leg ends after its timeout."""
        from fiasco_sim.navigation.path_following import PathFollower

        self._clear_path()
        path = None if self.planner is None else self.planner(pos, goal)
        if path is None or len(path) < 2:
            return
        self.path = np.asarray(path, dtype=np.float64)
        self._follower = PathFollower(self.path, self.speed, 1.0, self.lookahead, self.radius)
        self._deadline = time + max(
            min_time, 2.0 * self._follower.length / max(self.speed, 1e-6) + 10.0
        )

    def _path_direction(self, pos: np.ndarray) -> np.ndarray | None:
        """Unit direction towards the lookahead point of the current path; None at its end."""
        assert self._follower is not None  # only called while a path is followed
        fc = self._follower.command((pos[0], pos[1], 0.0))
        if fc.arrived:
            return None
        to = fc.lookahead_point - pos
        norm = float(np.hypot(*to))
        return None if norm < 1e-9 else to / norm

    def update(self, position: np.ndarray, time: float) -> np.ndarray | None:
        """Advance the state; returns the unit direction to drive in, or None (use the field)."""
        pos = np.asarray(position, dtype=np.float64)[:2]
        st = self.state
        if st.anchor is None:
            self.reset(pos, time)
            st = self.state
        assert st.anchor is not None
        if st.phase == EscapePhase.IDLE:
            if self.retreat > 0 and np.hypot(*(pos - self._trail[-1])) >= 0.25:
                self._trail.append(pos.copy())
                if len(self._trail) > 4096:
                    del self._trail[:1024]
            if np.hypot(*(pos - st.anchor)) > self.radius:
                st.anchor, st.anchor_time = pos.copy(), float(time)
                return None
            if time - st.anchor_time < self.limit:
                return None
            st.stuck_at = pos.copy()
            self.home = self._trail_point(pos) if self.retreat > 0 else self.start.copy()
            offset = pos - self.home
            st.came_from = (
                float(math.atan2(offset[1], offset[0]))
                if np.hypot(*offset) > self.radius
                else st.heading
            )
            st.phase, st.phase_start, st.count = EscapePhase.RETURNING, float(time), st.count + 1
            if np.hypot(*offset) > self.radius:
                # back along the trail: a short leg, so a short timeout (to the start: generous)
                self._plan_leg(
                    pos, self.home, time, 0.0 if self.retreat > 0 else self.return_timeout
                )
        if st.phase == EscapePhase.RETURNING:
            offset = self.home - pos
            dist = float(np.hypot(*offset))
            if self._follower is not None:
                if dist > self.radius and time < self._deadline:
                    direction = self._path_direction(pos)
                    if direction is not None:
                        return direction
            elif dist > self.radius and time - st.phase_start < self.return_timeout:
                return offset / dist
            st.heading = self._new_heading(st.came_from)
            st.phase, st.phase_start = EscapePhase.HEADING_OUT, float(time)
            self._clear_path()
            if self.out_distance > 0:
                goal = self.home + self.out_distance * np.array(
                    [math.cos(st.heading), math.sin(st.heading)]
                )
                self._plan_leg(pos, goal, time, self.out_time)
        if st.phase == EscapePhase.HEADING_OUT:
            if self._follower is not None:
                direction = self._path_direction(pos) if time < self._deadline else None
                if direction is not None:
                    return direction
            elif time - st.phase_start < self.out_time:
                assert st.heading is not None  # chosen when heading out began
                return np.array([math.cos(st.heading), math.sin(st.heading)])
            st.phase = EscapePhase.IDLE
            st.anchor, st.anchor_time = pos.copy(), float(time)
            self._trail.append(pos.copy())
            self._clear_path()
        return None
