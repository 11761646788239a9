"""``[sim]`` section of a task file: physics, sensor noise, camera and video settings.

Importing this module does not import MuJoCo, so task files validate quickly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from fiasco_sim.constraints import Constraint, Interval, check_constraints
from fiasco_sim.errors import ConfigError

_POSITIVE = Interval(float, 0, None, closed="neither", text="a positive number")
_NON_NEGATIVE = Interval(float, 0, None, closed="left")
_PIXELS = Interval(int, 8, 4096, text="between 8 and 4096 pixels")


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings; every noise is zero by default, so a run is exactly reproducible.

    Odometry noise is a random walk whose variance grows with the motion: after travelling
    ``d`` metres the position error has std ``odometry_translation_noise * sqrt(d)`` along
    each robot axis and the heading error gains std ``odometry_heading_noise * sqrt(d)``;
    turning ``a`` radians adds heading error with std ``odometry_rotation_noise * sqrt(a)``.
    """

    timestep: float = 0.005
    """Physics step in seconds."""
    control_period: float = 0.05
    """Seconds of simulated time per control step (``RobotSim.step_control``)."""
    max_linear_speed: float = 1.0
    """Base speed limit (m/s); commands are clipped to it."""
    max_angular_speed: float = 1.5
    """Base turn-rate limit (rad/s); commands are clipped to it."""
    odometry_translation_noise: float = 0.0
    """Std of the position error (m) after 1 m travelled (random walk, m per sqrt(m))."""
    odometry_heading_noise: float = 0.0
    """Std of the heading error (rad) after 1 m travelled (rad per sqrt(m))."""
    odometry_rotation_noise: float = 0.0
    """Std of the heading error (rad) after turning 1 rad (rad per sqrt(rad))."""
    range_noise: float = 0.0
    """Std of Gaussian noise added to each range reading (m)."""
    range_max: float = 8.0
    """Range reported when a beam hits nothing or farther than this (m)."""
    head_fovy: float = 60.0
    """Vertical field of view of the head camera (degrees)."""
    camera_width: int = 320
    """Default head-camera image width (pixels)."""
    camera_height: int = 240
    """Default head-camera image height (pixels)."""
    top_size: int = 640
    """Default side of the top-down map view (pixels)."""
    znear: float = 0.03
    """Near clipping distance of the cameras (m), independent of the scene's size."""
    video_width: int = 640
    """Video frame width (pixels)."""
    video_height: int = 480
    """Video frame height (pixels)."""
    video_fps: int = 10
    """Video frames per second of simulated time."""
    video_offsamples: int = 4
    """Multisampling of the video renderer (the robot's own views use none)."""
    video_shadows: bool = True
    """Shadows in video frames (the robot's own views never have them)."""
    video_reflections: bool = False
    """Reflections in video frames."""
    fuse_static: bool = True
    """Compile the scene with static bodies fused into the world (same geometry and geom
    names, several times faster physics; body names of static items are gone)."""

    _parameter_constraints: ClassVar[dict[str, list[Constraint | None]]] = {
        "timestep": [
            Interval(
                float,
                0,
                0.05,
                closed="right",
                text="a positive number of at most 0.05 s (coarser steps break contacts)",
            )
        ],
        **{
            name: [_POSITIVE]
            for name in (
                "control_period",
                "max_linear_speed",
                "max_angular_speed",
                "range_max",
                "znear",
            )
        },
        **{
            name: [_NON_NEGATIVE]
            for name in (
                "odometry_translation_noise",
                "odometry_heading_noise",
                "odometry_rotation_noise",
                "range_noise",
            )
        },
        "head_fovy": [Interval(float, 1.0, 170.0, text="between 1 and 170 degrees")],
        **{
            name: [_PIXELS]
            for name in ("camera_width", "camera_height", "top_size", "video_width", "video_height")
        },
        "video_fps": [Interval(int, 1, 120, text="between 1 and 120")],
        "video_offsamples": [Interval(int, 0, 16, text="between 0 and 16")],
    }

    def validate(self, prefix: str = "sim") -> None:
        """Check the constraint table, then the rules between keys; raise :class:`ConfigError`
        naming the key."""
        check_constraints(self, prefix)
        if self.control_period < self.timestep:
            key = f"{prefix}.control_period" if prefix else "control_period"
            raise ConfigError(
                f"{key}: must be at least one physics step ({self.timestep} s), "
                f"got {self.control_period}"
            )

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control step (at least one)."""
        return max(1, round(self.control_period / self.timestep))
