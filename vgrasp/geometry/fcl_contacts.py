"""Geometry-only contacts: the hand model's collision shapes against an object mesh, with python-fcl.

No physics here. The hand is the same set of shapes the physics hand collides with
(:mod:`vgrasp.hand.urdf`): one capsule per bone (proximal, middle, distal of each finger, thumb
included) and the palm box. The object is its closed mesh as an fcl BVH, in the **object frame**:
hand poses given to :class:`HandMeshContacts` are expressed in the object frame, and the contacts
come back in it (``Contact.point`` on the object's surface, ``Contact.normal`` the outward face
normal of the mesh triangle that was hit).

A link touches the object when its signed distance to the mesh is ≤ :data:`CONTACT_TOLERANCE_M`.
Per link:

* distance in ``[0, tolerance]`` — the contact point is fcl's nearest point on the mesh, the normal
  the outward normal of that nearest triangle;
* penetrating — the link's *axis* (the capsule's segment, or the palm box shrunk to its mid-plane)
  is queried: while the axis is still outside, its nearest mesh point and triangle are the contact,
  the depth is ``radius − axis distance``; when even the axis is inside, fcl's collision contacts
  are used and the deepest one (triangle of that contact) is taken.

Contacts carry no force (``force=None``): the rules then use ``finger_force``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Sequence

import fcl
import numpy as np

from ..contacts import ELEMENTS, PALM_INDEX, FingerContacts, aggregate_by_finger, ContactSet
from ..hand.model import BONES, HandModel
from ..hand.urdf import capsule_segment
from ..objects.geometry import ObjectGeometry
from ..units import FINGERS

#: Contact distance tolerance (m). PyBullet keeps convex shapes ~1 mm apart (its collision margin,
#: docs/objects.md): a physics contact appears at about 1 mm separation, so geometry-only contacts
#: use the same 1 mm.
CONTACT_TOLERANCE_M = 1e-3
#: Radius (m) of the thin capsule standing in for a bone's axis when the bone penetrates the mesh:
#: small against any finger radius (8–11 mm) yet a proper fcl capsule.
AXIS_RADIUS_M = 1e-4
#: Thickness (m) of the palm's mid-plane box used the same way for a penetrating palm.
PALM_AXIS_HALF_M = 1e-4
#: fcl collision contacts requested for a deeply penetrating link (the deepest is kept).
MAX_COLLISION_CONTACTS = 64
#: A nearest point within this distance (m) of a triangle's edge lies on that edge (or vertex): the
#: triangles sharing it are all "hit", and the one whose normal best matches the separation
#: direction (mesh point → link) is taken. Without this an edge contact would get whichever of the
#: two faces fcl happened to report (e.g. a box's top face for a finger resting on its side).
EDGE_EPS_M = 1e-6

#: Link order: finger-major (thumb..pinky), bones proximal, middle, distal; the palm last (index 15).
N_BONE_LINKS = 15
PALM_LINK = 15


@dataclass(frozen=True)
class LinkContact:
    """One link's contact with the mesh (object frame).

    element : 0..4 = thumb..pinky, 5 = palm; bone : "proximal" | "middle" | "distal" | None (palm);
    point : (3,) m on the mesh; normal : (3,) outward unit normal of ``triangle``;
    distance : m, signed (negative = penetration depth); triangle : mesh face index.
    """

    element: int
    bone: str | None
    point: np.ndarray
    normal: np.ndarray
    distance: float
    triangle: int

    @property
    def finger(self) -> str:
        return ELEMENTS[self.element]

    def to_dict(self) -> dict:
        return {"finger": self.finger, "bone": self.bone, "point": self.point.tolist(),
                "normal": self.normal.tolist(), "distance_m": self.distance, "triangle": self.triangle}


def _frame_from_z(d: np.ndarray) -> np.ndarray:
    """(k, 3) unit directions -> (k, 3, 3) rotations whose z column is ``d`` (the roll is arbitrary)."""
    k = len(d)
    helper = np.zeros((k, 3))
    use_x = np.abs(d[:, 0]) < 0.9
    helper[use_x, 0] = 1.0
    helper[~use_x, 1] = 1.0
    x = np.cross(helper, d)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(d, x)
    return np.stack([x, y, d], axis=2)


class HandMeshContacts:
    """Contacts of a :class:`HandModel` at a pose with one object mesh (fcl objects built once).

    Parameters
    ----------
    model : HandModel
    geometry : ObjectGeometry
        The object's mesh (object frame) and face normals.
    tolerance : float, m
        Contact distance tolerance (default :data:`CONTACT_TOLERANCE_M`).

    Only the transforms of the 16 link objects change between queries (``setTransform``), so one
    instance serves many poses.
    """

    def __init__(self, model: HandModel, geometry: ObjectGeometry, tolerance: float = CONTACT_TOLERANCE_M):
        if not (math.isfinite(tolerance) and 0 <= tolerance < 0.05):
            raise ValueError(f"tolerance must be in [0, 0.05) m, got {tolerance}")
        self.model = model
        self.geometry = geometry
        self.tolerance = float(tolerance)
        self.face_normals = geometry.face_normals
        self._verts = geometry.vertices
        self._faces = geometry.faces
        self._vertex_faces = np.asarray(geometry.mesh.vertex_faces)  # (V, k) padded with -1
        self._mesh = fcl.CollisionObject(geometry.bvh(), fcl.Transform())
        lo, hi = geometry.bounds
        self._centre = (lo + hi) / 2
        self._radius = float(np.linalg.norm(hi - lo) / 2)
        radii, cyl, cz = [], [], []
        self._links, self._axes = [], []
        for f in model.fingers:
            for k, bone in enumerate(BONES):
                c_len, c_z = capsule_segment(float(f.lengths[k]), f.radius, distal=(k == 2))
                radii.append(f.radius)
                cyl.append(c_len)
                cz.append(c_z)
                self._links.append(fcl.CollisionObject(fcl.Capsule(f.radius, c_len), fcl.Transform()))
                self._axes.append(fcl.CollisionObject(fcl.Capsule(AXIS_RADIUS_M, c_len), fcl.Transform()))
        he = np.asarray(model.palm_half_extents, dtype=float)
        self._links.append(fcl.CollisionObject(fcl.Box(*(2 * he)), fcl.Transform()))
        # the palm's "axis": its mid-plane across the palm normal (y), a thin box
        self._axes.append(fcl.CollisionObject(fcl.Box(2 * he[0], 2 * PALM_AXIS_HALF_M, 2 * he[2]), fcl.Transform()))
        self._palm_half_y = float(he[1])
        self.radii = np.array(radii)  # (15,)
        self._cyl = np.array(cyl)
        self._cz = np.array(cz)
        # bounding-sphere radius of each link around its centre (cull links far from the mesh)
        self._link_reach = np.concatenate([self._cyl / 2 + self.radii, [float(np.linalg.norm(he))]])
        self.elements = np.array([i // 3 for i in range(N_BONE_LINKS)] + [PALM_INDEX])
        self.bones = tuple(BONES[i % 3] for i in range(N_BONE_LINKS)) + (None,)
        self._dreq = fcl.DistanceRequest(enable_nearest_points=True)
        self._creq = fcl.CollisionRequest(num_max_contacts=MAX_COLLISION_CONTACTS, enable_contact=True)

    # -- link poses -------------------------------------------------------------------------------
    def link_poses(self, angles, palm_position, palm2world) -> tuple[np.ndarray, np.ndarray]:
        """Centres (16, 3) m and rotations (16, 3, 3) of the links (shape z axis = capsule axis).

        ``palm_position`` / ``palm2world`` are the palm frame in the object frame.
        """
        pts = self.model.fk_world(angles, palm_position, palm2world)  # (5, 4, 3)
        start = pts[:, :3].reshape(-1, 3)
        vec = (pts[:, 1:] - pts[:, :3]).reshape(-1, 3)
        d = vec / np.linalg.norm(vec, axis=1, keepdims=True)
        centres = np.empty((16, 3))
        rots = np.empty((16, 3, 3))
        centres[:15] = start + d * self._cz[:, None]
        rots[:15] = _frame_from_z(d)
        r = np.asarray(palm2world, dtype=float)
        centres[15] = np.asarray(palm_position, dtype=float) + r @ self.model.palm_box_center
        rots[15] = r
        return centres, rots

    def _set(self, i: int, centre, rot) -> None:
        tf = fcl.Transform(rot, centre)
        self._links[i].setTransform(tf)
        self._axes[i].setTransform(tf)

    def _near(self, centres: np.ndarray, only=None) -> list[int]:
        """Links whose bounding sphere comes within tolerance of the mesh's bounding sphere."""
        gap = np.linalg.norm(centres - self._centre, axis=1) - self._radius - self._link_reach
        idx = np.nonzero(gap <= self.tolerance)[0].tolist()
        if only is not None:
            allowed = set(only)
            idx = [i for i in idx if i in allowed]
        return idx

    # -- queries ------------------------------------------------------------------------------------
    def distances(self, angles, palm_position, palm2world, links: Sequence[int] | None = None) -> np.ndarray:
        """Distances (16,) m of each link to the mesh: ≥ 0 apart, −1 (fcl's value) when penetrating,
        ``inf`` for links not queried (far away, or not in ``links``)."""
        centres, rots = self.link_poses(angles, palm_position, palm2world)
        return self._distances(centres, rots, links)

    def _distances(self, centres, rots, links=None) -> np.ndarray:
        out = np.full(16, np.inf)
        for i in self._near(centres, links):
            self._set(i, centres[i], rots[i])
            out[i] = fcl.distance(self._mesh, self._links[i], self._dreq, fcl.DistanceResult())
        return out

    def link_contacts(self, angles, palm_position, palm2world) -> list[LinkContact]:
        """Every link within tolerance of the mesh (at most one contact per link)."""
        centres, rots = self.link_poses(angles, palm_position, palm2world)
        return self._link_contacts(centres, rots)

    def _link_contacts(self, centres, rots) -> list[LinkContact]:
        out = []
        tol = self.tolerance
        for i in self._near(centres):
            self._set(i, centres[i], rots[i])
            res = fcl.DistanceResult()
            d = fcl.distance(self._mesh, self._links[i], self._dreq, res)
            if d > tol:
                continue
            if d >= 0:
                point, tri, dist, sep = res.nearest_points[0], res.b1, d, res.nearest_points[1] - res.nearest_points[0]
            else:
                point, tri, dist, sep = self._penetration(i)
            if tri < 0 or tri >= len(self.face_normals):  # pragma: no cover - fcl always names a triangle
                continue
            point = np.array(point, dtype=float)
            tri = self._resolve_face(int(tri), point, sep)
            out.append(LinkContact(int(self.elements[i]), self.bones[i], point,
                                   self.face_normals[tri].copy(), float(dist), int(tri)))
        return out

    def _resolve_face(self, tri: int, point: np.ndarray, sep) -> int:
        """The face to take the normal from when ``point`` lies on an edge or vertex of ``tri``."""
        if sep is None:
            return tri
        sep = np.asarray(sep, dtype=float)
        ns = float(np.linalg.norm(sep))
        if ns < 1e-12:
            return tri
        v = self._verts[self._faces[tri]]
        # distance of the point to each edge of the triangle
        on_edge = False
        for a, b in ((0, 1), (1, 2), (2, 0)):
            e = v[b] - v[a]
            t = min(1.0, max(0.0, float((point - v[a]) @ e) / float(e @ e)))
            if np.linalg.norm(point - (v[a] + t * e)) < EDGE_EPS_M:
                on_edge = True
                break
        if not on_edge:
            return tri
        cands = set()
        for vi in self._faces[tri]:
            cands.update(int(f) for f in self._vertex_faces[vi] if f >= 0)
        best, best_dot = tri, float(self.face_normals[tri] @ sep) / ns
        for f in sorted(cands):
            if f == tri or not self._on_face(f, point):
                continue
            dot = float(self.face_normals[f] @ sep) / ns
            if dot > best_dot + 1e-12:
                best, best_dot = f, dot
        return best

    def _on_face(self, f: int, point: np.ndarray) -> bool:
        """Whether ``point`` lies on the closed triangle ``f`` (within :data:`EDGE_EPS_M`)."""
        a, b, c = self._verts[self._faces[f]]
        n = self.face_normals[f]
        if abs(float((point - a) @ n)) > EDGE_EPS_M:
            return False
        # barycentric coordinates in the plane
        v0, v1, v2 = b - a, c - a, point - a
        d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
        d20, d21 = v2 @ v0, v2 @ v1
        den = d00 * d11 - d01 * d01
        if den <= 0:
            return False
        y = (d11 * d20 - d01 * d21) / den
        z = (d00 * d21 - d01 * d20) / den
        scale = math.sqrt(max(d00, d11))
        tol = EDGE_EPS_M / scale
        return y >= -tol and z >= -tol and y + z <= 1 + tol

    def _penetration(self, i: int) -> tuple[np.ndarray, int, float, np.ndarray | None]:
        """(point, triangle, signed distance, separation direction or None) of a penetrating link."""
        res = fcl.DistanceResult()
        da = fcl.distance(self._mesh, self._axes[i], self._dreq, res)
        half = self.radii[i] if i < N_BONE_LINKS else self._palm_half_y
        if da >= 0:
            return res.nearest_points[0], res.b1, float(da - half), res.nearest_points[1] - res.nearest_points[0]
        cres = fcl.CollisionResult()
        fcl.collide(self._mesh, self._links[i], self._creq, cres)
        if not cres.contacts:  # pragma: no cover - distance said they intersect
            return np.zeros(3), -1, 0.0, None
        best = max(cres.contacts, key=lambda c: (c.penetration_depth, -c.b1))
        return best.pos, best.b1, -float(half + best.penetration_depth), None

    def contact_set(self, angles, palm_position, palm2world) -> ContactSet:
        """The link contacts as a :class:`ContactSet` (unknown forces)."""
        lc = self.link_contacts(angles, palm_position, palm2world)
        if not lc:
            return ContactSet.empty()
        return ContactSet(np.stack([c.point for c in lc]), np.stack([c.normal for c in lc]),
                          np.full(len(lc), np.nan), np.array([c.element for c in lc], dtype=np.int64),
                          tuple(c.bone for c in lc))

    def finger_contacts(self, angles, palm_position, palm2world) -> FingerContacts:
        """Per-finger aggregate (SPEC §4) of the link contacts: what the rules consume."""
        return aggregate_by_finger(self.contact_set(angles, palm_position, palm2world))


def finger_contacts_to_dict(fc: FingerContacts) -> dict:
    """JSON-ready per-finger contacts."""
    palm = None
    if fc.palm is not None:
        p, n, f = fc.palm
        palm = {"point": np.asarray(p).tolist(), "normal": np.asarray(n).tolist(),
                "force": None if f != f else float(f)}
    return {
        "fingers": [FINGERS[i] for i in fc.fingers.tolist()],
        "points": fc.points.tolist(),
        "normals": fc.normals.tolist(),
        "forces": [None if f != f else float(f) for f in fc.forces.tolist()],
        "palm": palm,
    }


def finger_contacts_from_dict(d: dict) -> FingerContacts:
    """Inverse of :func:`finger_contacts_to_dict` (validated)."""
    palm = None
    if d.get("palm") is not None:
        pm = d["palm"]
        palm = (np.asarray(pm["point"], dtype=float), np.asarray(pm["normal"], dtype=float),
                float("nan") if pm.get("force") is None else float(pm["force"]))
    forces = [float("nan") if f is None else float(f) for f in d["forces"]]
    if not d["fingers"]:
        return FingerContacts(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), palm, 0)
    return FingerContacts.from_fingers(d["fingers"], d["points"], d["normals"], forces, palm=palm)


__all__ = ["AXIS_RADIUS_M", "CONTACT_TOLERANCE_M", "HandMeshContacts", "LinkContact", "PALM_LINK",
           "finger_contacts_from_dict", "finger_contacts_to_dict"]
