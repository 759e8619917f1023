"""Geometry-only view of an object, for contact queries without physics (python-fcl BVH), and vertical
ray queries on a mesh (:func:`surface_heights`, trimesh's ray-triangle intersector)."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import trimesh

from .mesh import mass_properties, process_mesh
from .spec import ObjectSpec


@dataclass(frozen=True, eq=False)
class ObjectGeometry:
    """A closed mesh in the object frame with outward face normals.

    mesh
        ``trimesh.Trimesh``, metres, object frame (the frame :func:`load_object` positions).
    name
        Object name.
    com
        (3,) m, centre of mass (uniform density) in the object frame.
    surface
        How the mesh was made (:data:`~vgrasp.objects.mesh.SURFACE_KINDS`): ``"mesh"`` (one body as
        read), ``"union"`` (the outer surface of a hull set's union: no face inside the solid), or
        ``"bodies"`` (a hull set whose union failed: faces inside the solid remain).

    The face normals (:attr:`face_normals`, (F, 3) unit) point out of the solid: the mesh is
    consistently wound with positive volume (checked by mesh processing).
    """

    mesh: trimesh.Trimesh
    name: str
    com: np.ndarray = field(repr=False)
    surface: str = "mesh"

    @classmethod
    def from_spec(cls, spec: ObjectSpec) -> "ObjectGeometry":
        """Process the spec's mesh (read, scale, repair) without touching physics or the cache."""
        processed = process_mesh(spec.mesh, spec.scale)
        com = mass_properties(processed.mesh, spec.material.density).com
        return cls(mesh=processed.mesh, name=spec.name, com=com, surface=processed.surface)

    @classmethod
    def from_prepared(cls, prepared) -> "ObjectGeometry":
        """The mesh stored in a cache entry (identical to what the physics body was built from)."""
        return cls(mesh=prepared.mesh(), name=prepared.name, com=np.asarray(prepared.com, dtype=float),
                   surface=prepared.surface)

    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) m."""
        return np.asarray(self.mesh.vertices, dtype=float)

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) vertex indices, counter-clockwise seen from outside."""
        return np.asarray(self.mesh.faces, dtype=np.int64)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) outward unit normals."""
        return np.asarray(self.mesh.face_normals, dtype=float)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) m, axis-aligned bounds in the object frame."""
        return np.asarray(self.mesh.bounds, dtype=float)

    @property
    def bounding_radius(self) -> float:
        """m, the largest distance of a vertex from the COM."""
        return float(np.max(np.linalg.norm(self.vertices - self.com, axis=1)))

    def bvh(self):
        """A python-fcl ``BVHModel`` of the mesh (built once, then reused)."""
        return self._bvh

    @cached_property
    def _bvh(self):
        import fcl

        model = fcl.BVHModel()
        model.beginModel(len(self.vertices), len(self.faces))
        model.addSubModel(self.vertices, self.faces.astype(np.int32))
        model.endModel()
        return model


def surface_heights(mesh: trimesh.Trimesh, xy) -> np.ndarray:
    """Heights (m) where the vertical line through ``xy`` crosses the surface of ``mesh``.

    trimesh's ray-triangle intersector (:class:`trimesh.ray.ray_triangle.RayMeshIntersector`, which needs
    ``rtree``) casts two rays from ``(x, y, 0)``, up and down: from the frame's z = 0 plane the height of a
    horizontal face comes out exactly as its vertices' z (the ray parameter is that z), so a floor
    height is the mesh's own number.

    Parameters
    ----------
    mesh
        A triangle mesh, m.
    xy
        (2,) m, the line's position.

    Returns
    -------
    (K,) z values, ascending; a line through an edge or vertex may list a height more than once.
    Faces parallel to the line (no extent in x/y) are not crossed.
    """
    from trimesh.ray.ray_triangle import RayMeshIntersector

    x, y = (float(v) for v in np.asarray(xy, dtype=float).reshape(2))
    origins = np.array([[x, y, 0.0], [x, y, 0.0]])
    directions = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    locations, _, _ = RayMeshIntersector(mesh).intersects_location(origins, directions, multiple_hits=True)
    return np.sort(np.asarray(locations, dtype=float).reshape(-1, 3)[:, 2])
