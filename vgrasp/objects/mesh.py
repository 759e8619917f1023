"""Mesh processing: read, scale, repair-or-refuse, the outer surface of a hull set, mass properties,
convexity and convex parts.

Pure geometry (trimesh + numpy, manifold3d for the union of a hull set); no physics. Every mesh that
leaves :func:`process_mesh` is closed (watertight), consistently wound with outward face normals, and
encloses a positive volume, in the object frame (the mesh file's own frame, scaled). A mesh of several
connected bodies (a set of convex hulls, e.g. V-HACD's output) leaves it as the outer surface of their
union (:func:`outer_surface`), so no face lies inside the solid.

Note: this trimesh install has no ``rtree``, so nothing here uses trimesh's ray/proximity queries.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from .spec import MESH_SUFFIXES

log = logging.getLogger(__name__)

#: A mesh whose volume is at least this share of its convex hull's volume is treated as convex and
#: collides as its hull (the hull then adds at most 1 % volume). Judgement call; part of the cache key.
CONVEX_VOLUME_RATIO = 0.99
#: A repaired mesh enclosing less than this share of its hull's volume is a sheet, not a solid: refuse.
MIN_SOLID_RATIO = 1e-4
#: The sizes a mesh may have, largest extent in m (after its scale). Below 1 mm it is of the order of
#: the contacts' 1 mm tolerance and far below a fingertip pad's radius (and trimesh's face normals of
#: a 0.1 µm cube are zero); above 10 m it is no object a hand holds — most often a mesh exported in
#: millimetres, which wants ``scale = 0.001`` — and coordinates of 1e300 overflow the repair.
MIN_EXTENT_M = 1e-3
MAX_EXTENT_M = 10.0
#: Faces above which a warning is logged: hull/decomposition size costs physics time (docs/pybullet.md).
LARGE_MESH_FACES = 50_000
#: Seams narrower than this (m) between the bodies of a hull set are closed by the union: each convex
#: body grows by half of it (its face planes move out by that) before the union, so the surface lies
#: SEAM_GAP_M / 2 outside the hulls (a sharp corner up to GROWN_CORNER_CAP times that). Bodies that a
#: decomposer meant to touch are left a few µm apart: over 329 pybullet_data hull sets (duck, teddy,
#: objects/mug, every third random_urdfs) 1,658 of the 8,660 gaps between the exact union's pieces are
#: below 20 µm, 26 lie in 20–50 µm, 6,761 are over 1 mm (docs/objects.md). Judgement call; part of
#: the cache key through PIPELINE_VERSION.
SEAM_GAP_M = 50e-6
#: A grown hull's corner moves at most this many times the growth (SEAM_GAP_M / 2): moving the face
#: planes moves a sharp corner further (by the growth over the sine of its half angle); over 1,114
#: pybullet_data hulls the median hull's farthest corner moves 1.7 ×, 61 hulls have one beyond 4 ×,
#: the worst 70 × (1.75 mm). Beyond the cap the corner is bevelled. Judgement call.
GROWN_CORNER_CAP = 4.0
#: How the processed mesh's surface was made: one body as read; the outer surface of the union of
#: several bodies; the bodies as they are, faces inside the solid included (the union failed).
SURFACE_KINDS = ("mesh", "union", "bodies")


@dataclass(frozen=True)
class ProcessedMesh:
    """A closed, outward-wound mesh in the object frame.

    mesh
        ``trimesh.Trimesh`` (metres, object frame, scale applied).
    repairs
        What was changed to make it closed, e.g. ``("merged 24 duplicate vertices", "filled 1 hole")``;
        empty when the file was already clean.
    bodies
        The repaired mesh before the union: the closed bodies as they were read (the convex parts of a
        hull set); ``None`` when it is ``mesh`` itself (one body, or the union failed).
    surface
        One of :data:`SURFACE_KINDS`: ``"mesh"`` (one body), ``"union"`` (the outer surface of
        several bodies), ``"bodies"`` (several bodies whose union failed: faces inside the solid
        remain; ``surface_note`` says why).
    surface_note
        Why the union failed, else ``""``.
    """

    mesh: trimesh.Trimesh
    repairs: tuple[str, ...]
    bodies: trimesh.Trimesh | None = None
    surface: str = "mesh"
    surface_note: str = ""

    @property
    def parts_mesh(self) -> trimesh.Trimesh:
        """The closed bodies before the union (``mesh`` when there was none): what collision parts are
        made of."""
        return self.mesh if self.bodies is None else self.bodies


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body properties of a closed mesh at a density.

    volume (m³), mass (kg), com (3,) m in the object frame, inertia (3, 3) kg·m² about the COM in
    object axes, principal_moments (3,) kg·m² ascending, principal_axes (3, 3) rotation whose columns
    are the principal axes in object axes (det = +1).
    """

    volume: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    principal_moments: np.ndarray
    principal_axes: np.ndarray


# -- reading --------------------------------------------------------------------------------------
def read_mesh(path) -> trimesh.Trimesh:
    """Read a mesh file (obj, stl, ply, glb/gltf, off) as one triangle mesh, unprocessed.

    Scenes (glb, multi-object obj) are concatenated in their scene-graph placement.

    Raises
    ------
    InputError
        Missing file, unsupported suffix, unreadable content, or no triangles.
    """
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"{path}: unsupported mesh format {path.suffix!r}; use one of {list(MESH_SUFFIXES)}")
    if not path.is_file():
        raise InputError(f"{path}: no such mesh file")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise InputError(f"{path}: cannot read mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputError(f"{path}: no triangles in the mesh")
    return trimesh.Trimesh(np.asarray(loaded.vertices, dtype=float), np.asarray(loaded.faces, dtype=np.int64),
                           process=False)


def read_obj_groups(path) -> list[trimesh.Trimesh]:
    """The ``o``/``g`` groups of an OBJ file as separate meshes (e.g. VHACD output, one hull each).

    Faces before any group line form a group of their own. Texture/normal indices are ignored.
    """
    path = Path(path)
    verts: list[list[float]] = []
    groups: list[list[list[int]]] = [[]]
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        tag = parts[0]
        try:
            if tag == "v":
                verts.append([float(x) for x in parts[1:4]])
            elif tag in ("o", "g"):
                if groups[-1]:
                    groups.append([])
            elif tag == "f":
                idx = []
                for tok in parts[1:]:
                    i = int(tok.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                for k in range(1, len(idx) - 1):  # fan-triangulate polygons
                    groups[-1].append([idx[0], idx[k], idx[k + 1]])
        except ValueError:
            raise InputError(f"{path}:{lineno}: malformed OBJ line {line.strip()!r}") from None
    v = np.asarray(verts, dtype=float).reshape(-1, 3)
    out = []
    for g in groups:
        if not g:
            continue
        f = np.asarray(g, dtype=np.int64)
        if f.min() < 0 or f.max() >= len(v):
            raise InputError(f"{path}: face index out of range (file has {len(v)} vertices)")
        m = trimesh.Trimesh(v, f, process=False)
        m.remove_unreferenced_vertices()
        out.append(m)
    if not out:
        raise InputError(f"{path}: no faces in the file")
    return out


def scale_matrix(scale) -> np.ndarray:
    """4×4 homogeneous scaling for a (3,) per-axis scale."""
    s = np.asarray(scale, dtype=float)
    return np.diag([s[0], s[1], s[2], 1.0])


# -- repair ---------------------------------------------------------------------------------------
def _edge_face_counts(mesh: trimesh.Trimesh) -> tuple[int, int]:
    """(boundary edges used by one face, non-manifold edges used by more than two)."""
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.sum(counts == 1)), int(np.sum(counts > 2))


def _boundary_loops(mesh: trimesh.Trimesh) -> list[list[tuple[int, int]]] | None:
    """Directed boundary edges chained into closed loops, or ``None`` when they do not chain."""
    edges = mesh.edges  # directed, in face winding order
    key = np.sort(edges, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = edges[counts[inv.ravel()] == 1]
    nxt: dict[int, int] = {}
    for a, b in boundary:
        if int(a) in nxt:  # a vertex where two boundary loops touch: ambiguous
            return None
        nxt[int(a)] = int(b)
    loops = []
    seen: set[int] = set()
    for start in list(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            if v not in nxt:
                return None
            loop.append((v, nxt[v]))
            v = nxt[v]
        if v != start:
            return None
        loops.append(loop)
    return loops


def _fill_holes(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int]:
    """Close every boundary loop with a fan around its centroid. Returns (mesh, holes filled)."""
    loops = _boundary_loops(mesh)
    if not loops:
        return mesh, 0
    verts = [np.asarray(mesh.vertices)]
    faces = [np.asarray(mesh.faces)]
    n = len(mesh.vertices)
    for loop in loops:
        ids = np.array([a for a, _ in loop])
        centre = mesh.vertices[ids].mean(axis=0)
        verts.append(centre[None, :])
        # the existing face has edge a->b; the patch must traverse it b->a to be consistently wound
        faces.append(np.array([[b, a, n] for a, b in loop], dtype=np.int64))
        n += 1
    out = trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=False)
    return out, len(loops)


def repair_mesh(mesh: trimesh.Trimesh, label: str) -> ProcessedMesh:
    """Make ``mesh`` closed and outward-wound, or refuse.

    Steps: drop non-finite input; merge duplicate vertices; drop degenerate and duplicate faces; fill
    holes (a fan per boundary loop); fix winding and orientation per connected body.

    Raises
    ------
    InputError
        ``"{label}: not watertight after repair: ..."`` with the open/non-manifold edge counts, or
        a mesh that encloses no volume.
    """
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if not np.all(np.isfinite(v)):
        raise InputError(f"{label}: mesh has non-finite vertex coordinates")
    if len(f) < 4:
        raise InputError(f"{label}: a closed mesh needs at least 4 faces, got {len(f)}")
    if len(mesh.faces) > LARGE_MESH_FACES:
        log.warning("%s: %d faces; large meshes cost physics and contact time", label, len(f))
    repairs: list[str] = []
    m = trimesh.Trimesh(v, f, process=False)
    n_v = len(m.vertices)
    m.merge_vertices(merge_tex=True, merge_norm=True)
    if len(m.vertices) < n_v:
        repairs.append(f"merged {n_v - len(m.vertices)} duplicate vertices")
    n_f = len(m.faces)
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) < n_f:
        repairs.append(f"removed {n_f - len(m.faces)} degenerate or duplicate faces")
    open_edges, nonmanifold = _edge_face_counts(m)
    if nonmanifold:
        raise InputError(f"{label}: not watertight: {nonmanifold} non-manifold edges (shared by more than two "
                         f"faces); cannot repair automatically")
    if open_edges:
        m, holes = _fill_holes(m)
        if holes:
            repairs.append(f"filled {holes} hole{'s' if holes != 1 else ''} ({open_edges} open edges)")
    before = m.faces.copy()
    trimesh.repair.fix_normals(m, multibody=True)
    if not np.array_equal(before, m.faces):
        repairs.append("fixed face winding/orientation")
    if not m.is_watertight:
        open_edges, nonmanifold = _edge_face_counts(m)
        raise InputError(f"{label}: not watertight after repair: {open_edges} open edges, {nonmanifold} "
                         f"non-manifold edges; close the mesh in a mesh editor")
    if not m.is_winding_consistent:
        raise InputError(f"{label}: inconsistent face winding that could not be fixed")
    hull_volume = float(m.convex_hull.volume)
    if not (m.volume > 0 and m.volume >= MIN_SOLID_RATIO * hull_volume):
        raise InputError(f"{label}: the mesh encloses no volume ({m.volume:.3g} m³ vs hull {hull_volume:.3g} m³); "
                         f"it is a sheet, not a solid")
    return ProcessedMesh(m, tuple(repairs))


def process_mesh(path, scale=(1.0, 1.0, 1.0)) -> ProcessedMesh:
    """Read ``path``, apply the (3,) ``scale``, repair or refuse (see :func:`repair_mesh`); a mesh of
    several bodies becomes the outer surface of their union (:func:`outer_surface`)."""
    repaired = _repaired(path, scale)
    mesh, surface, note = outer_surface(repaired.mesh)
    if surface == "bodies":
        log.warning("%s: %s; its geometry keeps the faces inside the solid", path, note)
    if surface == "mesh":
        return repaired
    bodies = repaired.mesh if surface == "union" else None
    return ProcessedMesh(mesh, repaired.repairs, bodies=bodies, surface=surface, surface_note=note)


def check_size(mesh: trimesh.Trimesh, label: str) -> None:
    """Refuse a mesh (the whole object, after its scale) whose largest extent over the vertices its faces
    use is outside :data:`MIN_EXTENT_M` – :data:`MAX_EXTENT_M`; non-finite vertices are refused by
    :func:`repair_mesh`."""
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    used = v[np.unique(f[(f >= 0) & (f < len(v))])]
    used = used[np.all(np.isfinite(used), axis=1)]
    extent = float(np.ptp(used, axis=0).max()) if len(used) else 0.0
    if len(used) and not MIN_EXTENT_M <= extent <= MAX_EXTENT_M:
        hint = " (a mesh in millimetres wants scale = 0.001)" if extent > MAX_EXTENT_M else ""
        raise InputError(f"{label}: the mesh is {extent:.3g} m across, outside the {MIN_EXTENT_M:g}–{MAX_EXTENT_M:g} m "
                         f"an object to grasp may be{hint}")


def _repaired(path, scale) -> ProcessedMesh:
    mesh = read_mesh(path)
    t = scale_matrix(scale)
    mesh.apply_transform(t)
    check_size(mesh, str(path))
    try:
        return repair_mesh(mesh, str(path))
    except InputError:
        # An OBJ of several closed groups that touch (a set of hulls sharing vertices) is
        # non-manifold once merged; each group on its own may still be closed.
        if Path(path).suffix.lower() != ".obj":
            raise
        groups = read_obj_groups(path)
        if len(groups) < 2:
            raise
    done = []
    for i, g in enumerate(groups):
        g.apply_transform(t)
        done.append(repair_mesh(g, f"{path} (group {i})"))
    merged = trimesh.util.concatenate([d.mesh for d in done])
    repairs = [f"repaired {len(groups)} OBJ groups separately (they touch)"]
    repairs += [r for d in done for r in d.repairs]
    return ProcessedMesh(merged, tuple(repairs))


# -- the outer surface of a hull set --------------------------------------------------------------
def _unit_ball() -> np.ndarray:
    """(12, 3) vertices of an icosahedron of circumradius 1 (a ball's stand-in for hull growth)."""
    return np.asarray(trimesh.creation.icosahedron().vertices, dtype=float)


#: The inradius of :func:`_unit_ball`'s icosahedron (circumradius 1): its faces' distance from the
#: centre, √3 (3 + √5) / (3 √(10 + 2√5)) ≈ 0.795. A hull grown by that icosahedron scaled by
#: ``grow / ICOSAHEDRON_INRADIUS`` contains every point within ``grow`` of the hull (the icosahedron
#: then contains the ball of radius ``grow``).
ICOSAHEDRON_INRADIUS = math.sqrt(3) * (3 + math.sqrt(5)) / (3 * math.sqrt(10 + 2 * math.sqrt(5)))


def _grown_hull(manifold3d, vertices: np.ndarray, grow: float):
    """The convex hull of ``vertices`` (V, 3) with every face plane moved ``grow`` (m) outward, as a
    manifold3d ``Manifold``: faces keep their normals and edges stay sharp (an edge contact takes the
    normal of one of its faces, as on any other mesh). A corner that would move more than
    :data:`GROWN_CORNER_CAP` × ``grow`` is bevelled there (cut by the hull grown by the icosahedron of
    that circumradius, whose faces lie at 0.795 of it: the bevel sits 3.2–4 × ``grow`` out). Where qhull refuses the planes (a degenerate hull), the hull grown by a ball of radius
    ``grow`` instead (its Minkowski sum with an icosahedron that contains that ball,
    :data:`ICOSAHEDRON_INRADIUS`, so seams up to ``2 · grow`` close there too)."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    ball = _unit_ball()
    try:
        planes = ConvexHull(vertices).equations.copy()  # n·x + d ≤ 0 inside, unit n
        planes[:, 3] -= grow
        cap = ConvexHull((vertices[:, None, :] + GROWN_CORNER_CAP * grow * ball[None]).reshape(-1, 3)).equations
        corners = HalfspaceIntersection(np.vstack([planes, cap]), vertices.mean(axis=0)).intersections
    except Exception:  # qhull's errors (flat or degenerate point sets) have no common public type
        corners = (vertices[:, None, :] + (grow / ICOSAHEDRON_INRADIUS) * ball[None]).reshape(-1, 3)
    return manifold3d.Manifold.hull_points(corners)


def outer_surface(mesh: trimesh.Trimesh, seam_gap: float = SEAM_GAP_M) -> tuple[trimesh.Trimesh, str, str]:
    """The outer surface of a closed mesh's connected bodies: ``(mesh, surface, note)``.

    One body: ``(mesh, "mesh", "")``, the same object, untouched. Several bodies: the boolean union
    with manifold3d (exact and robust on closed meshes; PyPI ``manifold3d``), after each convex body
    (volume ≥ :data:`CONVEX_VOLUME_RATIO` × its hull's, what it collides as) is replaced by its hull
    grown by ``seam_gap / 2`` (:func:`_grown_hull`) so that seams narrower than ``seam_gap`` close; a
    body that is not convex enters as it is. (That convexity test is a fact about the input mesh, so it
    uses the default ratio even when a :class:`~vgrasp.objects.decompose.DecompositionConfig` with
    another ``convex_ratio`` decides what the object collides as: the geometry does not depend on the
    collision settings, and a body it takes as convex differs from its hull by under 1 % of the
    hull's volume.) Returns ``(union, "union", "")``. Never raises: when
    manifold3d is missing or the union is refused or not a closed outward-wound solid, returns
    ``(mesh, "bodies", why)``.
    """
    bodies = mesh.split(only_watertight=False)
    if len(bodies) < 2:
        return mesh, "mesh", ""
    try:
        import manifold3d
    except ImportError:
        return mesh, "bodies", f"{len(bodies)} bodies and no manifold3d to unite them"
    try:
        grow = 0.5 * float(seam_gap)
        parts = []
        for b in bodies:
            hull = b.convex_hull
            if b.volume >= CONVEX_VOLUME_RATIO * hull.volume:
                part = _grown_hull(manifold3d, np.asarray(hull.vertices, dtype=float), grow)
            else:
                part = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.asarray(b.vertices, dtype=float),
                                                             tri_verts=np.asarray(b.faces, dtype=np.uint64)))
            if part.status() != manifold3d.Error.NoError:
                return mesh, "bodies", f"union of {len(bodies)} bodies refused: a body is {part.status()}"
            parts.append(part)
        union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
        if union.status() != manifold3d.Error.NoError:
            return mesh, "bodies", f"union of {len(bodies)} bodies failed: {union.status()}"
        out = union.to_mesh64()
        result = trimesh.Trimesh(np.asarray(out.vert_properties, dtype=float)[:, :3],
                                 np.asarray(out.tri_verts, dtype=np.int64), process=False)
    except Exception as exc:  # a native library's failure must not stop the object from loading
        return mesh, "bodies", f"union of {len(bodies)} bodies failed ({type(exc).__name__}: {exc})"
    if not (len(result.faces) >= 4 and result.is_watertight and result.is_winding_consistent and result.volume > 0):
        return mesh, "bodies", f"the union of {len(bodies)} bodies is not a closed outward-wound solid"
    return result, "union", ""


# -- mass properties ------------------------------------------------------------------------------
def mass_properties(mesh: trimesh.Trimesh, density: float) -> MassProperties:
    """Volume, mass, COM and inertia of a closed mesh of uniform ``density`` (kg/m³).

    For a mesh made of several overlapping closed parts the volume is the sum of the parts', so
    overlaps count twice; :func:`process_mesh` hands out the union of such parts instead.
    """
    props = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    volume = float(props.volume)
    com = np.asarray(props.center_mass, dtype=float)
    inertia = np.asarray(props.inertia, dtype=float)
    inertia = 0.5 * (inertia + inertia.T)
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    return MassProperties(volume=volume, mass=float(props.mass), com=com, inertia=inertia,
                          principal_moments=moments, principal_axes=axes)


# -- convexity ------------------------------------------------------------------------------------
def convexity(mesh: trimesh.Trimesh) -> float:
    """Volume of the mesh over the volume of its convex hull (1.0 = convex)."""
    return float(mesh.volume / mesh.convex_hull.volume)


def convex_bodies(mesh: trimesh.Trimesh, ratio: float = CONVEX_VOLUME_RATIO) -> list[trimesh.Trimesh] | None:
    """If ``mesh`` is two or more closed bodies that are each convex, their hulls; else ``None``.

    pybullet_data's duck, teddy and random_urdfs meshes are such sets (VHACD outputs): they are their
    own decomposition.
    """
    bodies = mesh.split(only_watertight=False)
    if len(bodies) < 2:
        return None
    hulls = []
    for b in bodies:
        if not b.is_watertight or b.volume <= 0:
            return None
        h = b.convex_hull
        if b.volume < ratio * h.volume:
            return None
        hulls.append(h)
    return hulls


def hulls_of_parts(parts: list[trimesh.Trimesh], label: str) -> list[trimesh.Trimesh]:
    """Convex hulls of the given parts; refuses a part with no volume."""
    out = []
    for i, p in enumerate(parts):
        try:
            h = p.convex_hull
        except Exception as exc:  # qhull fails on flat/degenerate point sets
            raise InputError(f"{label}: convex part {i} is degenerate ({exc})") from None
        if not (h.volume > 0):
            raise InputError(f"{label}: convex part {i} has no volume")
        out.append(h)
    return out


def write_obj(path, parts: list[trimesh.Trimesh], *, precision: int = 7) -> None:
    """Write meshes as one OBJ file, one ``o part_<i>`` group per mesh (PyBullet: one hull each)."""
    lines = ["# written by vgrasp.objects.mesh.write_obj"]
    offset = 1
    fmt = f"{{:.{precision}g}}"
    for i, p in enumerate(parts):
        lines.append(f"o part_{i}")
        for x, y, z in np.asarray(p.vertices, dtype=float):
            lines.append(f"v {fmt.format(x)} {fmt.format(y)} {fmt.format(z)}")
        for a, b, c in np.asarray(p.faces, dtype=np.int64) + offset:
            lines.append(f"f {a} {b} {c}")
        offset += len(p.vertices)
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
