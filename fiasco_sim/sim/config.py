"""``[sim]`` section of a task file: physics, sensor noise, camera and video settings.

Importing this module does not import MuJoCo, so task files validate quickly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fiasco_sim.errors import ConfigError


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

    def validate(self, prefix: str = "sim") -> None:
        """Check value ranges; raise :class:`ConfigError` naming the key."""
        def key(name: str) -> str:
            return f"{prefix}.{name}" if prefix else name

        def positive(name: str) -> None:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{key(name)}: must be a positive number, got {value!r}")

        def non_negative(name: str) -> None:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"{key(name)}: must be >= 0, got {value!r}")

        for name in ("timestep", "control_period", "max_linear_speed", "max_angular_speed",
                     "range_max", "znear"):
            positive(name)
        for name in ("odometry_translation_noise", "odometry_heading_noise",
                     "odometry_rotation_noise", "range_noise"):
            non_negative(name)
        if self.timestep > 0.05:
            raise ConfigError(f"{key('timestep')}: {self.timestep} s is too coarse for contacts (at most 0.05)")
        if self.control_period < self.timestep:
            raise ConfigError(
                f"{key('control_period')}: must be at least one physics step ({self.timestep} s), got {self.control_period}"
            )
        if not 1.0 <= self.head_fovy <= 170.0:
            raise ConfigError(f"{key('head_fovy')}: must be between 1 and 170 degrees, got {self.head_fovy}")
        for name in ("camera_width", "camera_height", "top_size", "video_width", "video_height"):
            value = getattr(self, name)
            if not 8 <= value <= 4096:
                raise ConfigError(f"{key(name)}: must be between 8 and 4096 pixels, got {value}")
        if not 1 <= self.video_fps <= 120:
            raise ConfigError(f"{key('video_fps')}: must be between 1 and 120, got {self.video_fps}")
        if not 0 <= self.video_offsamples <= 16:
            raise ConfigError(f"{key('video_offsamples')}: must be between 0 and 16, got {self.video_offsamples}")

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control step (at least one)."""
        return max(1, round(self.control_period / self.timestep))
