"""From an :class:`ObjectSpec` to a cached URDF: process the mesh, compute mass properties, pick
or compute the convex collision parts, and publish the cache entry.

Collision parts, in order of preference:

1. ``hull`` — the mesh is convex (volume ≥ ``convex_ratio`` × hull volume): its convex hull.
2. ``parts-file`` — the spec names a ``collision`` file: its groups (OBJ ``o``/``g``) or connected
   bodies (other formats), each replaced by its hull. The shipped concave objects use this.
3. ``mesh-parts`` — the mesh already is a set of closed convex bodies (pybullet_data's VHACD outputs):
   the bodies as read, before :func:`~vgrasp.objects.mesh.process_mesh` unites them.
4. ``vhacd`` — PyBullet's V-HACD (needs a Sim; see :mod:`vgrasp.objects.decompose`).

Mass properties, bounds, the geometry (``mesh.npz``) and the visual come from the processed mesh:
for a hull set the outer surface of the union, whose volume counts an overlap once.

COM handling: the URDF link frame is the mesh frame; the ``<inertial>`` origin is placed at the COM,
rotated onto the principal axes, with a diagonal inertia. PyBullet's base pose is that inertial
frame; :class:`~vgrasp.objects.body.ObjectBody` converts to and from the object frame.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from . import cache
from .decompose import DecompositionConfig, vhacd
from .mesh import (GROWN_CORNER_CAP, SEAM_GAP_M, convex_bodies, convexity, hulls_of_parts, mass_properties,
                   process_mesh, read_mesh, read_obj_groups, scale_matrix, write_obj)
from .spec import ObjectSpec
from .urdf import object_urdf

#: Bumped whenever the pipeline's output for the same inputs changes (part of the cache key).
#: 2: a mesh of several bodies is the outer surface of their union (mass, geometry, visual).
#: 3: a degenerate (flat) hull of such a set grows by the full SEAM_GAP_M / 2 (was 0.795 × it).
PIPELINE_VERSION = 3
#: Collision parts whose bounding box differs from the mesh's by more than this share of the mesh's
#: size are refused: usually a collision file at the wrong scale or in another frame.
PARTS_BOUNDS_TOL = 0.1
#: Colours per material name for the PyBullet visual (cosmetic).
MATERIAL_RGBA = {
    "wood": (0.76, 0.60, 0.42, 1.0), "beech": (0.80, 0.65, 0.45, 1.0), "plywood": (0.85, 0.75, 0.55, 1.0),
    "ceramic": (0.93, 0.93, 0.90, 1.0), "rubber": (0.85, 0.25, 0.20, 1.0), "steel": (0.55, 0.57, 0.60, 1.0),
    "aluminium": (0.75, 0.77, 0.80, 1.0), "polypropylene": (0.30, 0.55, 0.80, 1.0),
}
DEFAULT_RGBA = (0.6, 0.6, 0.65, 1.0)
DECOMPOSED_METHODS = ("parts-file", "mesh-parts", "vhacd")


@dataclass(frozen=True, eq=False)
class PreparedObject:
    """A published cache entry and the object's rigid-body metadata.

    mass (kg), volume (m³), com (3,) m and inertia (3, 3) kg·m² about the COM in object axes,
    bounds (2, 3) m object-frame AABB, bounding_radius (m) = max distance of a vertex from the COM,
    method (how collision parts were made, see module doc), n_parts, decomposed (more than a hull),
    repairs (what mesh repair changed), from_cache (this call found the entry already built),
    surface and surface_note (:class:`~vgrasp.objects.mesh.ProcessedMesh`: ``"mesh"``, ``"union"``,
    or ``"bodies"`` with why the union failed).
    """

    name: str
    key: str
    directory: Path
    mass: float
    volume: float
    com: np.ndarray
    inertia: np.ndarray
    principal_moments: np.ndarray
    principal_axes: np.ndarray
    bounds: np.ndarray
    bounding_radius: float
    method: str
    n_parts: int
    n_faces: int
    convexity: float
    repairs: tuple[str, ...]
    from_cache: bool = field(default=False)
    surface: str = "mesh"
    surface_note: str = ""

    @property
    def urdf(self) -> Path:
        return self.directory / "object.urdf"

    @property
    def decomposed(self) -> bool:
        return self.method in DECOMPOSED_METHODS

    def mesh(self) -> trimesh.Trimesh:
        """The processed mesh (object frame, metres), exactly as used for mass and geometry."""
        data = np.load(self.directory / "mesh.npz")
        return trimesh.Trimesh(data["vertices"], data["faces"], process=False)

    def to_meta(self) -> dict:
        return {
            "name": self.name, "key": self.key, "version": PIPELINE_VERSION, "mass": self.mass,
            "volume": self.volume, "com": self.com.tolist(), "inertia": self.inertia.tolist(),
            "principal_moments": self.principal_moments.tolist(), "principal_axes": self.principal_axes.tolist(),
            "bounds": self.bounds.tolist(), "bounding_radius": self.bounding_radius, "method": self.method,
            "n_parts": self.n_parts, "n_faces": self.n_faces, "convexity": self.convexity,
            "repairs": list(self.repairs), "surface": self.surface, "surface_note": self.surface_note,
        }

    @classmethod
    def from_meta(cls, meta: dict, directory: Path, *, from_cache: bool) -> "PreparedObject":
        a = np.asarray
        return cls(name=meta["name"], key=meta["key"], directory=directory, mass=float(meta["mass"]),
                   volume=float(meta["volume"]), com=a(meta["com"], float), inertia=a(meta["inertia"], float),
                   principal_moments=a(meta["principal_moments"], float),
                   principal_axes=a(meta["principal_axes"], float), bounds=a(meta["bounds"], float),
                   bounding_radius=float(meta["bounding_radius"]), method=meta["method"],
                   n_parts=int(meta["n_parts"]), n_faces=int(meta["n_faces"]),
                   convexity=float(meta["convexity"]), repairs=tuple(meta["repairs"]), from_cache=from_cache,
                   surface=str(meta.get("surface", "mesh")), surface_note=str(meta.get("surface_note", "")))


def content_key(spec: ObjectSpec, config: DecompositionConfig) -> str:
    """Hash of everything that determines the entry: mesh (and collision) file bytes, scale,
    material, decomposition parameters, visual mesh path, pipeline version, and the version of
    manifold3d (which unites a hull set; ``none`` when it is missing, so installing it rebuilds the
    entry). Not the name or notes."""
    h = hashlib.sha256()

    def add(tag: str, data: bytes) -> None:
        h.update(tag.encode() + b"\0" + len(data).to_bytes(8, "little") + data)

    add("version", str(PIPELINE_VERSION).encode())
    # the union's engine and its judgement calls (docs/objects.md, "Hull sets"): a change of either
    # changes the union's geometry and mass, so it is a different entry
    add("union", f"{_union_engine()} {SEAM_GAP_M!r} {GROWN_CORNER_CAP!r}".encode())
    try:
        add("mesh", spec.mesh.read_bytes())
        add("collision", spec.collision.read_bytes() if spec.collision else b"")
    except OSError as exc:
        raise InputError(f"{spec.name}: cannot read mesh file ({exc})") from None
    add("format", spec.mesh.suffix.lower().encode())
    add("visual", str(spec.visual.resolve()).encode() if spec.visual else b"")
    add("scale", repr(tuple(spec.scale)).encode())
    add("material", repr(spec.material.key()).encode())
    add("decomposition", repr(config.key()).encode())
    return h.hexdigest()[:32]


def _union_engine() -> str:
    """``"manifold3d <version>"``, or ``"none"`` when it cannot be imported (as mesh processing sees it)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        import manifold3d  # noqa: F401
    except ImportError:
        return "none"
    try:
        return f"manifold3d {version('manifold3d')}"
    except PackageNotFoundError:  # importable but not installed as a distribution (a source tree)
        return "manifold3d"


def _read_collision_parts(spec: ObjectSpec) -> list[trimesh.Trimesh]:
    path = spec.collision
    assert path is not None
    if path.suffix.lower() == ".obj":
        parts = read_obj_groups(path)
    else:
        parts = read_mesh(path).split(only_watertight=False)
    t = scale_matrix(spec.scale)
    for p in parts:
        p.apply_transform(t)
    return hulls_of_parts(parts, str(path))


def _check_parts_bounds(parts: list[trimesh.Trimesh], mesh: trimesh.Trimesh, label: str) -> None:
    lo = np.min([p.bounds[0] for p in parts], axis=0)
    hi = np.max([p.bounds[1] for p in parts], axis=0)
    size = float(np.max(mesh.extents))
    err = float(np.max(np.abs(np.concatenate([lo - mesh.bounds[0], hi - mesh.bounds[1]]))))
    if err > PARTS_BOUNDS_TOL * size:
        raise InputError(f"{label}: collision parts' bounds {np.round([lo, hi], 4).tolist()} do not match the "
                         f"mesh's {np.round(mesh.bounds, 4).tolist()} (wrong scale or frame?)")


def prepare_object(spec: ObjectSpec, *, sim=None, cache_dir=None,
                   decomposition: DecompositionConfig | None = None) -> PreparedObject:
    """Build (or find) the cache entry of ``spec``.

    Parameters
    ----------
    spec
        The object.
    sim
        A :class:`~vgrasp.sim.Sim`; needed only when the mesh must be decomposed with V-HACD.
    cache_dir
        Cache root; default from :func:`vgrasp.objects.cache.cache_root`.
    decomposition
        :class:`DecompositionConfig`; part of the cache key.

    Raises
    ------
    InputError
        The mesh cannot be read, repaired or decomposed (one line naming the file).
    ValueError
        A V-HACD decomposition is needed and no ``sim`` was given.
    """
    config = decomposition or DecompositionConfig()
    root = cache.cache_root(cache_dir)
    key = content_key(spec, config)
    meta = cache.read_entry(root, key)
    if meta is not None and meta.get("version") == PIPELINE_VERSION:
        return PreparedObject.from_meta(meta, root / key, from_cache=True)

    processed = process_mesh(spec.mesh, spec.scale)
    mesh = processed.mesh
    props = mass_properties(mesh, spec.material.density)
    ratio = convexity(mesh)
    label = str(spec.mesh)
    with cache.building(root, key) as tmp:
        if spec.collision is not None:
            parts, method = _read_collision_parts(spec), "parts-file"
            _check_parts_bounds(parts, mesh, str(spec.collision))
        elif ratio >= config.convex_ratio:
            parts, method = [mesh.convex_hull], "hull"
        elif (bodies := convex_bodies(processed.parts_mesh, config.convex_ratio)) is not None:
            parts, method = bodies, "mesh-parts"
        else:
            if sim is None:
                raise ValueError(f"{spec.name}: the mesh is concave (volume/hull = {ratio:.3f}) and needs a V-HACD "
                                 f"decomposition, which needs a Sim: pass sim=...")
            parts, method = vhacd(sim, mesh, tmp, config, label), "vhacd"
        radius = float(np.max(np.linalg.norm(mesh.vertices - props.com, axis=1)))
        prepared = PreparedObject(
            name=spec.name, key=key, directory=root / key, mass=props.mass, volume=props.volume, com=props.com,
            inertia=props.inertia, principal_moments=props.principal_moments, principal_axes=props.principal_axes,
            bounds=np.asarray(mesh.bounds, dtype=float), bounding_radius=radius, method=method,
            n_parts=len(parts), n_faces=len(mesh.faces), convexity=ratio, repairs=processed.repairs,
            surface=processed.surface, surface_note=processed.surface_note,
        )
        write_obj(tmp / "visual.obj", [mesh])
        write_obj(tmp / "collision.obj", parts)
        np.savez(tmp / "mesh.npz", vertices=np.asarray(mesh.vertices, dtype=float),
                 faces=np.asarray(mesh.faces, dtype=np.int64))
        if spec.visual is not None:
            visual_file, visual_scale = str(spec.visual.resolve()), spec.scale
        else:
            visual_file, visual_scale = "visual.obj", (1.0, 1.0, 1.0)
        (tmp / "object.urdf").write_text(object_urdf(
            name=spec.name, mass=props.mass, com=props.com, principal_axes=props.principal_axes,
            principal_moments=props.principal_moments, friction=spec.material.friction,
            restitution=spec.material.restitution, collision_file="collision.obj", visual_file=visual_file,
            visual_scale=visual_scale, rgba=MATERIAL_RGBA.get(spec.material.name, DEFAULT_RGBA)), encoding="utf-8")
        cache.write_json(tmp / cache.META_FILE, prepared.to_meta())
    return prepared
