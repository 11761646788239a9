"""Wheel odometry: integrates the base's measured velocity, with seeded random-walk drift."""

from __future__ import annotations

import math

import numpy as np

from fiasco_sim.geometry import wrap_angle


class Odometry:
    """Dead-reckoned pose ``(x, y, yaw)`` from robot-frame velocities.

    Each update takes the base velocity measured in the robot frame (what wheel encoders
    give) and integrates it along the *odometry's own* heading, so heading errors turn into
    position drift as on a real robot. Noise is a random walk whose variance grows with the
    distance travelled and the angle turned (see :class:`~fiasco_sim.sim.config.SimConfig`);
    with all noise zero no random numbers are drawn and the estimate equals the true pose up
    to rounding.
    """

    def __init__(
        self,
        translation_noise: float,
        heading_noise: float,
        rotation_noise: float,
        rng: np.random.Generator,
    ) -> None:
        self.translation_noise = float(translation_noise)
        self.heading_noise = float(heading_noise)
        self.rotation_noise = float(rotation_noise)
        self.noisy = max(self.translation_noise, self.heading_noise, self.rotation_noise) > 0
        self.rng = rng
        self.x = self.y = self.yaw = 0.0
        self.distance = 0.0

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Restart dead reckoning at the pose ``(x, y, yaw)``."""
        self.x, self.y, self.yaw = float(x), float(y), float(yaw)
        self.distance = 0.0

    def update(self, vx: float, vy: float, wz: float, dt: float) -> None:
        """Integrate one step of robot-frame velocity ``(vx, vy, wz)`` over ``dt`` seconds."""
        dx, dy, dyaw = vx * dt, vy * dt, wz * dt
        if self.noisy:
            ds = math.hypot(dx, dy)
            if ds > 0 or dyaw != 0:
                e = self.rng.standard_normal(3)
                root_ds = math.sqrt(ds)
                dx += self.translation_noise * root_ds * e[0]
                dy += self.translation_noise * root_ds * e[1]
                dyaw += (
                    math.sqrt(self.heading_noise**2 * ds + self.rotation_noise**2 * abs(dyaw))
                    * e[2]
                )
            self.distance += ds
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self.x += c * dx - s * dy
        self.y += s * dx + c * dy
        self.yaw += dyaw

    def pose(self) -> np.ndarray:
        """``np.array([x, y, yaw])`` with yaw wrapped to (-pi, pi]."""
        return np.array([self.x, self.y, wrap_angle(self.yaw)])
