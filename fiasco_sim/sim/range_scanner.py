"""The robot's planar range scanner: 60 beams over 360 degrees from one origin on the base.

The robot model carries a rangefinder sensor on each of its ``range_00`` .. ``range_59``
sites (0.30 m above the floor, all on one body at one point). MuJoCo's sensor stage tests
every geom, one ray at a time; :class:`RangeScanner` casts the same rays with one
``mj_multiRay`` from the shared origin, with geoms beyond ``range_max`` culled and the same
exclusion (the sites' body), so it reads what the rangefinders would at a fraction of their
cost in a large scene.

The beams are horizontal at one height that never changes (the base moves in x, y and yaw
only), so a static geom lying wholly above or below that plane can never be hit: most items
on shelves, shelf boards, lintels. The scanner moves such geoms to geom group
:data:`OFF_SCAN_GROUP` and leaves that group out of its rays, which reads exactly what casting
against every geom reads, for fewer ray-geom tests. Every view of the sim shows that group.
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
#: Geom group of static world geoms that the scan plane never meets (the rays skip it; the
#: sim's renders show it like group 0).
OFF_SCAN_GROUP = 3
#: The groups the rays test: all but :data:`OFF_SCAN_GROUP`.
SCANNED_GROUPS = np.array(
    [int(g != OFF_SCAN_GROUP) for g in range(mujoco.mjNGROUP)], dtype=np.uint8
)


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
            raise FiascoError(
                "robot range sites range_00..range_59 must share one body and one origin"
            )
        self.body_id = int(bodies.pop())
        self.off_plane = self._group_off_plane_geoms(refs)
        """Mask over geoms: static geoms moved to :data:`OFF_SCAN_GROUP` (the rays skip them)."""
        self._geomid = np.zeros(N_RANGE_BEAMS, dtype=np.int32)
        self._dist = np.zeros(N_RANGE_BEAMS)
        self._rng: np.random.Generator | None = None

    def _group_off_plane_geoms(self, refs: RobotReferences) -> np.ndarray:
        """Move static group-0 geoms that lie wholly above or below the beams' plane to
        :data:`OFF_SCAN_GROUP`; the mask of those moved. Nothing moves unless the scan plane
        provably stays put: the sites' body hangs from the world through the planar base
        joints only, and the beams are horizontal."""
        model = self.model
        moved = np.zeros(model.ngeom, dtype=bool)
        planar = {int(model.jnt_dofadr[j]) for j in range(model.njnt)} & set(refs.base_dof)
        body = self.body_id
        while body != 0:
            joints = range(
                int(model.body_jntadr[body]),
                int(model.body_jntadr[body]) + int(model.body_jntnum[body]),
            )
            if any(int(model.jnt_dofadr[j]) not in planar for j in joints):
                return moved
            body = int(model.body_parentid[body])
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        beams = data.site_xmat[self.site_ids][:, 2::3]  # each site's z axis
        tilt = float(np.abs(beams[:, 2]).max())
        if tilt > 1e-9:
            return moved
        height = float(data.site_xpos[self.site_ids[0], 2])
        band = (
            tilt * self.config.range_max + 1e-6
        )  # how far a beam's height can stray, plus a margin
        rot = data.geom_xmat.reshape(-1, 3, 3)
        centre_z = data.geom_xpos[:, 2] + np.einsum(
            "gj,gj->g", rot[:, 2, :], model.geom_aabb[:, :3]
        )
        half_z = np.einsum("gj,gj->g", np.abs(rot[:, 2, :]), model.geom_aabb[:, 3:])
        static = model.body_weldid[model.geom_bodyid] == 0
        moved = (
            static
            & (model.geom_group == 0)
            & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
            & ((centre_z - half_z > height + band) | (centre_z + half_z < height - band))
        )
        model.geom_group[moved] = OFF_SCAN_GROUP
        return moved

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
        mujoco.mj_multiRay(
            self.model,
            data,
            origin,
            beams,
            SCANNED_GROUPS,
            1,
            self.body_id,
            self._geomid,
            self._dist,
            None,
            N_RANGE_BEAMS,
            rmax,
        )
        raw = self._dist.copy()
        hit = raw >= 0
        distances = np.where(hit, raw, rmax)
        if self.config.range_noise > 0:
            if self._rng is None:
                raise FiascoError(
                    "RangeScanner: range_noise is set but no noise stream was given (reseed)"
                )
            noise = self._rng.standard_normal(distances.size) * self.config.range_noise
            distances = np.where(hit & (raw < rmax), distances + noise, distances)
        return np.clip(distances, 0.0, rmax), self._angles.copy()
