"""Objects in physics: load a cached URDF into a :class:`~vgrasp.sim.Sim` with its material.

This module calls PyBullet only through the ``sim.client`` it is given.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import pybullet

from .._quiet import silenced
from ..units import quat_to_mat
from .decompose import DecompositionConfig
from .geometry import ObjectGeometry
from .prepare import PreparedObject, prepare_object
from .spec import DIRECTION_TOL, ObjectSpec


def _pose(position, orientation) -> tuple[list[float], list[float]]:
    p = np.asarray(position, dtype=float)
    q = np.asarray(orientation, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be 3 finite numbers (m), got {position!r}")
    n = float(np.linalg.norm(q)) if q.shape == (4,) else 0.0
    if q.shape != (4,) or not np.isfinite(n) or abs(n - 1.0) > DIRECTION_TOL:
        raise ValueError(f"orientation must be a unit quaternion xyzw, got {orientation!r}")
    return p.tolist(), (q / n).tolist()


@dataclass(frozen=True, eq=False)
class ObjectBody:
    """An object loaded into a Sim.

    body_id
        PyBullet body unique id.
    spec, prepared
        The object and its cache entry (mass, COM, inertia, bounds, bounding radius, decomposition).

    PyBullet's base pose is the inertial (COM, principal-axes) frame; :meth:`pose` and
    :meth:`set_pose` work in the object (mesh) frame instead.
    """

    body_id: int
    spec: ObjectSpec
    prepared: PreparedObject
    sim: Any = field(repr=False)

    # -- metadata -----------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        return self.prepared.mass

    @property
    def com(self) -> np.ndarray:
        """(3,) m, centre of mass in the object frame."""
        return self.prepared.com

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) kg·m² about the COM, object axes."""
        return self.prepared.inertia

    @property
    def bounding_radius(self) -> float:
        return self.prepared.bounding_radius

    @property
    def decomposed(self) -> bool:
        return self.prepared.decomposed

    def metadata(self) -> dict:
        """JSON-ready summary: name, material, mass, com, inertia, bounds, radius, decomposition, and
        how the mesh's surface was made (``surface``: ``"mesh"``, ``"union"`` or ``"bodies"``)."""
        p, m = self.prepared, self.spec.material
        return {
            "name": self.spec.name, "body_id": self.body_id, "material": m.name, "friction": m.friction,
            "restitution": m.restitution, "density": m.density, "mass": p.mass, "volume": p.volume,
            "com": p.com.tolist(), "inertia": p.inertia.tolist(), "bounds": p.bounds.tolist(),
            "bounding_radius": p.bounding_radius, "decomposed": p.decomposed, "collision": p.method,
            "n_parts": p.n_parts, "repairs": list(p.repairs), "cache_key": p.key, "from_cache": p.from_cache,
            "surface": p.surface, "surface_note": p.surface_note,
        }

    @cached_property
    def geometry(self) -> ObjectGeometry:
        """The geometry-only view (the same processed mesh as the physics body)."""
        return ObjectGeometry.from_prepared(self.prepared)

    # -- pose ---------------------------------------------------------------------------------
    def _inertial(self) -> tuple[tuple, tuple]:
        info = self.sim.client.getDynamicsInfo(self.body_id, -1)
        return info[3], info[4]  # local inertial position / orientation in the link frame

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Object-frame pose in world: position (3,) m and quaternion (4,) xyzw."""
        c = self.sim.client
        com_pos, com_orn = c.getBasePositionAndOrientation(self.body_id)
        lp, lo = self._inertial()
        inv_p, inv_o = c.invertTransform(lp, lo)
        pos, orn = c.multiplyTransforms(com_pos, com_orn, inv_p, inv_o)
        return np.asarray(pos, dtype=float), np.asarray(orn, dtype=float)

    def set_pose(self, position, orientation=(0.0, 0.0, 0.0, 1.0)) -> None:
        """Teleport the object frame to ``position`` (m) / ``orientation`` (xyzw); zero velocity."""
        p, q = _pose(position, orientation)
        c = self.sim.client
        lp, lo = self._inertial()
        com_pos, com_orn = c.multiplyTransforms(p, q, lp, lo)
        c.resetBasePositionAndOrientation(self.body_id, com_pos, com_orn)
        c.resetBaseVelocity(self.body_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def world_vertices(self) -> np.ndarray:
        """(V, 3) m, the processed mesh's vertices at the current pose."""
        pos, orn = self.pose()
        v = np.asarray(self.geometry.mesh.vertices)
        return v @ quat_to_mat(orn).T + pos

    def lowest_z(self) -> float:
        """World z (m) of the mesh's lowest vertex at the current pose."""
        return float(self.world_vertices()[:, 2].min())


def load_object(sim, obj, position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0), *, fixed: bool = False,
                cache_dir=None, decomposition: DecompositionConfig | None = None) -> ObjectBody:
    """Load an object into ``sim`` with its object frame at ``position`` / ``orientation``.

    Parameters
    ----------
    sim
        :class:`~vgrasp.sim.Sim`.
    obj
        :class:`ObjectSpec`, or anything :func:`~vgrasp.objects.library.resolve_object` accepts.
    position, orientation
        (3,) m and (4,) xyzw of the object (mesh) frame in world.
    fixed
        Static body (e.g. the target board).

    Sets ``lateralFriction`` = μ of the material (the hand uses 1.0, PyBullet multiplies, so the
    pair coefficient is μ), ``restitution`` = the material's, rolling and spinning friction 0.
    """
    if not isinstance(obj, ObjectSpec):
        from .library import resolve_object

        obj = resolve_object(obj)
    p, q = _pose(position, orientation)
    prepared = prepare_object(obj, sim=sim, cache_dir=cache_dir, decomposition=decomposition)
    c = sim.client
    # PyBullet's importer prints its warnings (e.g. on a visual file it cannot read) on the C stdout,
    # which would break a command's one JSON object there
    with silenced("stdout"):
        body = c.loadURDF(str(prepared.urdf), basePosition=p, baseOrientation=q, useFixedBase=bool(fixed),
                          flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
    c.changeDynamics(body, -1, lateralFriction=obj.material.friction, restitution=obj.material.restitution,
                     rollingFriction=0.0, spinningFriction=0.0)
    return ObjectBody(body_id=body, spec=obj, prepared=prepared, sim=sim)
