"""The robot's planar range scanner: 60 beams over 360 degrees from one origin on the base.

The robot model carries a rangefinder sensor on each of its ``range_00`` .. ``range_59``
sites (0.30 m above the floor, all on one body at one point). MuJoCo's sensor stage tests
every geom, one ray at a time; :class:`RangeScanner` casts the same rays with one
``mj_multiRay`` from the shared origin, with geoms beyond ``range_max`` culled and the same
exclusion (the sites' body), so it reads what the rangefinders would at a fraction of their
cost in a large scene.
"""

# ruff: noqa: I001  (fiasco_sim.gl must be imported before mujoco)
from __future__ import annotations

import fiasco_sim.gl  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)

import math

import mujoco
import numpy as np

from fiasco_sim.errors import FiascoError
from fiasco_sim.sim.config import SimConfig
from fiasco_sim.sim.references import RobotReferences

N_RANGE_BEAMS = 60


class RangeScanner:
    """Range readings of the robot's ``range_NN`` rangefinders, cast in one batch.

    Public handles: ``sensor_ids`` and ``site_ids`` (model ids of the 60 beams), ``body_id``
    (the body the rays start from and ignore), :attr:`angles` (beam angles in the robot
    frame, counter-clockwise from forward). Noise comes from the stream given to :meth:`reseed`.
    """

    def __init__(self, refs: RobotReferences, config: SimConfig) -> None:
        model = refs.model
        self.model = model
        self.config = config
        sensors = [refs.sensor_id(f"range_{i:02d}") for i in range(N_RANGE_BEAMS)]
        if any(model.sensor_type[s] != mujoco.mjtSensor.mjSENS_RANGEFINDER for s in sensors):
            raise FiascoError("robot sensors range_00..range_59 must be rangefinders")
        self.sensor_ids = np.array(sensors)
        self.site_ids = np.array([model.sensor_objid[s] for s in sensors])
        angles = []
        for site in self.site_ids:
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, model.site_quat[site])
            zaxis = mat.reshape(3, 3)[:, 2]
            angles.append(math.atan2(zaxis[1], zaxis[0]))
        self._angles = np.array(angles)
        self._angles.flags.writeable = False
        bodies = set(model.site_bodyid[self.site_ids].tolist())
        if len(bodies) != 1 or np.ptp(model.site_pos[self.site_ids], axis=0).max() > 1e-9:
            raise FiascoError("robot range sites range_00..range_59 must share one body and one origin")
        self.body_id = int(bodies.pop())
        self._geomid = np.zeros(N_RANGE_BEAMS, dtype=np.int32)
        self._dist = np.zeros(N_RANGE_BEAMS)
        self._rng: np.random.Generator | None = None

    @property
    def angles(self) -> np.ndarray:
        """Beam angles (radians, robot frame), read-only, in beam order."""
        return self._angles

    @property
    def n_beams(self) -> int:
        """Number of beams (60)."""
        return N_RANGE_BEAMS

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw the reading noise from ``rng`` from now on."""
        self._rng = rng

    def scan(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """``(distances, angles)`` for the positions in ``data`` (kinematics must be current).

        No hit (or farther than ``range_max``) reads ``range_max``; ``range_noise`` adds
        Gaussian noise to real hits; readings stay in ``[0, range_max]``.
        """
        rmax = self.config.range_max
        origin = data.site_xpos[self.site_ids[0]].copy()
        beams = data.site_xmat[self.site_ids][:, 2::3].ravel()  # each site's z axis
        mujoco.mj_multiRay(self.model, data, origin, beams, None, 1, self.body_id,
                           self._geomid, self._dist, None, N_RANGE_BEAMS, rmax)
        raw = self._dist.copy()
        hit = raw >= 0
        distances = np.where(hit, raw, rmax)
        if self.config.range_noise > 0:
            if self._rng is None:
                raise FiascoError("RangeScanner: range_noise is set but no noise stream was given (reseed)")
            noise = self._rng.standard_normal(distances.size) * self.config.range_noise
            distances = np.where(hit & (raw < rmax), distances + noise, distances)
        return np.clip(distances, 0.0, rmax), self._angles.copy()
