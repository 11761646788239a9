"""The ``[navigation]`` task section: which navigator runs and its parameters.

Distances are metres, times seconds of simulated time, speeds m/s and rad/s. The mode is the
only thing a navigation ablation changes (``--set navigation.mode=astar``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal

from fiasco_sim.constraints import ConstraintTable, Interval, Options, check_constraints
from fiasco_sim.errors import ConfigError

_POSITIVE = Interval(float, 0, None, closed="neither", text="a positive number")
_NON_NEGATIVE = Interval(float, 0, None, closed="left", text="a non-negative number")


def _force_tables() -> Sequence[str]:
    from fiasco_sim.navigation.potential_field import FORCE_TABLES

    return tuple(FORCE_TABLES)


NavigationMode = Literal["potential_field", "astar", "ompl", "hybrid"]
PlannerName = Literal["rrtconnect", "rrtstar", "prmstar"]


@dataclass(frozen=True)
class NavigationConfig:
    """Parameters of the navigator (see ``docs/navigation.md`` for what each one does)."""

    mode: NavigationMode = "potential_field"
    # potential field (DESIGN.md §3.5)
    force_table: str = "attract_ignore"
    d_far: float = 6.0
    d_close: float = 1.0
    # item sources pull along the shortest free path on the prior map ("geodesic",
    # navigation/geodesic.py, on field_cell cells) or the straight line ("euclidean", the
    # paper's field; without a prior map the field is always euclidean)
    field_distance: Literal["geodesic", "euclidean"] = "geodesic"
    field_cell: float = 0.25
    # how the geodesic field combines its attracting sources: "strongest" follows the free
    # path of the one source that pulls hardest (|fᵢ| / pathᵢ), so the pull is a navigation
    # function with no local minimum; "sum" adds every source's path pull, which can balance
    # into a wall between sources on either side of a shelf (the straight-line field always
    # sums, as in the paper)
    field_attraction: Literal["strongest", "sum"] = "strongest"
    repulsion_gain: float = 4.0
    repulsion_range: float = 0.45
    # local-minimum escape
    escape_radius: float = 0.4
    escape_time: float = 12.0
    escape_out_time: float = 6.0
    escape_exclusion_deg: float = 60.0
    # escape legs follow A* paths on the map (prior map + recent scans) instead of straight
    # lines; heading out goes escape_out_distance m from the start (0: d_far, where new items
    # come into view)
    # the return leg goes back escape_retreat m along the robot's own trail (0: to the start,
    # the paper's return home); heading out then goes escape_out_distance m (0: d_far when
    # returning to the start, explore_radius after a retreat)
    escape_planned: bool = True
    escape_retreat: float = 3.0
    escape_out_distance: float = 0.0
    # exploration when nothing attracts (navigation/exploration.py): go to the reachable
    # explore_cell cell minimising (seconds spent within explore_radius of it) +
    # explore_distance_cost x (path distance in m); goals closer than explore_radius excluded
    explore: bool = True
    explore_cell: float = 0.25
    explore_radius: float = 4.0
    explore_distance_cost: float = 0.2
    # occupancy grid / planners
    cell_size: float = 0.05
    robot_radius: float = 0.3
    planning_margin: float = 0.1
    safety_distance: float = 0.1
    scan_max_range: float = 8.0
    unknown_is_free: bool = False
    use_prior_map: bool = True
    planner: PlannerName = "rrtconnect"
    planner_time: float = 0.5
    hybrid_planner: Literal["astar", "ompl"] = "astar"
    # path following
    max_linear_speed: float = 0.5
    max_angular_speed: float = 1.5
    lookahead: float = 0.35
    arrival_tolerance: float = 0.1
    scan_turn_speed: float = 1.2
    # stuck detection
    stuck_window: float = 4.0
    stuck_distance: float = 0.1

    _parameter_constraints: ClassVar[ConstraintTable] = {
        "force_table": [Options(_force_tables, "force table")],
        **{
            name: [_POSITIVE]
            for name in (
                "d_far",
                "d_close",
                "repulsion_range",
                "escape_radius",
                "escape_time",
                "escape_out_time",
                "scan_max_range",
                "planner_time",
                "max_linear_speed",
                "max_angular_speed",
                "lookahead",
                "arrival_tolerance",
                "scan_turn_speed",
                "stuck_window",
                "stuck_distance",
                "explore_cell",
                "explore_radius",
                "field_cell",
            )
        },
        "cell_size": [
            Interval(float, 0, 1.0, closed="right", text="a positive number of at most 1 m")
        ],
        **{
            name: [_NON_NEGATIVE]
            for name in (
                "repulsion_gain",
                "robot_radius",
                "planning_margin",
                "safety_distance",
                "escape_out_distance",
                "escape_retreat",
                "explore_distance_cost",
            )
        },
        "escape_exclusion_deg": [Interval(float, 0, 180, closed="left")],
    }

    def validate(self, prefix: str = "") -> None:
        """Check the constraint table, then the rules between keys; errors name the dotted key."""
        check_constraints(self, prefix)
        p = f"{prefix}." if prefix else ""
        if self.d_close >= self.d_far:
            raise ConfigError(
                f"{p}d_close: must be smaller than d_far ({self.d_far}), got {self.d_close}"
            )
