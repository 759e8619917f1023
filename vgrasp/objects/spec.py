"""Object specs: a mesh, its scale and its material, one TOML file per object.

A spec file (see ``docs/objects.md``)::

    name = "mug"
    mesh = "mug.obj"                 # relative to the spec file
    collision = "mug.parts.obj"      # optional: convex parts, one ``o`` group each
    scale = 1.0                      # or [sx, sy, sz]
    notes = "..."

    [material]
    preset = "ceramic"               # optional: start from vgrasp.objects.MATERIALS (numbers: vgrasp/objects/materials.py)
    name = "ceramic"
    friction = 0.5                   # μ, fingertip against this material (pair coefficient)
    restitution = 0.3
    density = 2300.0                 # kg/m³

    [material.rules]                 # optional per-material overrides for the grasp rules
    angle_deg = 100.0                # θ of Rule 2
    friction = 0.4                   # μ of the anti-disturbance rule

    [tool]                           # optional (the gun): points/axes in the object frame, metres
    muzzle = [0.17, 0.0, 0.11]
    barrel_axis = [1.0, 0.0, 0.0]
    grip_frame = { position = [...], orientation = [x, y, z, w] }

    [target]                         # optional (the target board)
    centre = [0.0, -0.006, 0.07]
    normal = [0.0, -1.0, 0.0]
    up = [0.0, 0.0, 1.0]

The dataclasses validate themselves in ``__post_init__`` (``ValueError`` quoting the value);
:func:`load_spec` turns any problem with a file into a one-line :class:`~vgrasp.errors.InputError`.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..config import MAX_FRICTION, MaterialOverride
from ..configio import Config, ConfigError, number, table, text
from ..errors import InputError
from .materials import DEFAULT_PRESET, PRESETS

#: Mesh formats accepted for ``mesh`` / ``collision`` / user meshes (trimesh loaders).
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
#: Object names: letters, digits and ``_ . - /`` (``/`` for pybullet_data names like ``random_urdfs/000``).
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_.\-/]+$")
#: Tolerance for "unit vector" and "perpendicular" checks on spec directions (dimensionless).
DIRECTION_TOL = 1e-6
#: Scale bounds: a mesh authored in millimetres needs 1e-3, one in metres 1; outside this is a typo.
SCALE_RANGE = (1e-6, 1e3)
#: Friction bounds for μ (PyBullet accepts any ≥ 0; above 5 no real material pair is that sticky).
FRICTION_RANGE = (0.0, MAX_FRICTION)
#: Density bounds in kg/m³: aerogel-ish foam (~1) to osmium (22,590).
DENSITY_RANGE = (1.0, 25_000.0)


def _vec(value, n: int, what: str) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in arr)


def _unit(value, what: str) -> tuple[float, float, float]:
    v = np.asarray(_vec(value, 3, what))
    norm = float(np.linalg.norm(v))
    if abs(norm - 1.0) > DIRECTION_TOL:
        raise ValueError(f"{what} must be a unit 3-vector, got {list(value)} (norm {norm:.6g})")
    return tuple(float(x) for x in v)


def _number(value, what: str, lo: float, hi: float, *, lo_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{what} must be a number, got {value!r}")
    x = float(value)
    ok = math.isfinite(x) and (lo < x if lo_open else lo <= x) and x <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ValueError(f"{what} must be in {bracket}{lo}, {hi}], got {value!r}")
    return x


# -- material --------------------------------------------------------------------------------
def _material_name(name: str, what: str) -> None:
    if not NAME_PATTERN.match(name):
        raise ValueError(f"{what} must be letters/digits/_.-, got {name!r}")


@dataclass(frozen=True)
class Material(Config):
    """Physical material of an object.

    name
        Label used to group results per material (sweeps recommend a setting per material).
    friction
        μ, the fingertip–object Coulomb coefficient. PyBullet multiplies the two bodies'
        ``lateralFriction`` (docs/pybullet.md); the hand uses 1.0, so the object's μ is the pair's μ.
    restitution
        Coefficient of restitution in [0, 1]. PyBullet also multiplies the two bodies' values, so it
        acts only against bodies with non-zero restitution (the hand and ``plane.urdf`` have 0).
    density
        kg/m³; mass and inertia come from density × the closed mesh's volume.
    rules
        The ``[material.rules]`` table: per-material overrides of the grasp rules' θ (Rule 2) and μ
        (anti-disturbance), a :class:`~vgrasp.config.MaterialOverride` (the type a grasp config's
        ``[materials.NAME]`` tables are read into; unset = use the rule config's value).
    """

    what = "material"

    name: str = text(check=_material_name)
    friction: float = number(ge=FRICTION_RANGE[0], le=FRICTION_RANGE[1])
    restitution: float = number(ge=0, le=1)
    density: float = number(ge=DENSITY_RANGE[0], le=DENSITY_RANGE[1], unit="kg/m³")
    rules: MaterialOverride = table(MaterialOverride)

    @property
    def rule_angle_deg(self) -> float | None:
        return self.rules.angle_deg

    @property
    def rule_friction(self) -> float | None:
        return self.rules.friction

    def rule_overrides(self) -> dict[str, float]:
        """The rule overrides that are set, as ``{"angle_deg": θ, "friction": μ}`` (keys optional)."""
        return self.rules.values()

    def key(self) -> tuple:
        """Everything that changes the generated URDF (for the content hash)."""
        return (self.name, self.friction, self.restitution, self.density)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Material":
        """Build from a ``[material]`` TOML table; ``preset`` starts from a named preset."""
        data = dict(data)
        preset = data.pop("preset", None)
        if preset is None:
            return super().from_dict(data)
        if preset not in MATERIALS:
            raise ConfigError(f"unknown material preset {preset!r}; known: {sorted(MATERIALS)}")
        p = MATERIALS[preset]
        base = {"name": p.name, "friction": p.friction, "restitution": p.restitution, "density": p.density,
                "rules": p.rules.values()}
        rules = data.get("rules", {})
        if isinstance(rules, Mapping):  # a preset's rule overrides, key by key replaced by the table's
            data["rules"] = {**base["rules"], **rules}
        return super().from_dict({**base, **data})


# -- tool and target frames ----------------------------------------------------------------------


#: The named presets as materials (their numbers and sources: :mod:`vgrasp.objects.materials`).
MATERIALS: dict[str, Material] = {name: Material(name, **values) for name, values in PRESETS.items()}
#: Material of a user mesh given without a spec: moulded ABS, the commonest household hard plastic.
DEFAULT_MATERIAL: Material = MATERIALS[DEFAULT_PRESET]

@dataclass(frozen=True)
class ToolSpec:
    """Where a hand-held tool (the gun) shoots from, in the object frame (metres).

    muzzle
        (3,) the point a shot leaves from.
    barrel_axis
        (3,) unit vector, the shot direction.
    grip_position, grip_orientation
        The grip frame: (3,) position and (4,) quaternion xyzw. Its axes: x along the barrel
        (forward), z up the grip toward the slide, y = z × x (the gun's left side).
    """

    muzzle: tuple[float, float, float]
    barrel_axis: tuple[float, float, float]
    grip_position: tuple[float, float, float]
    grip_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "muzzle", _vec(self.muzzle, 3, "tool.muzzle"))
        object.__setattr__(self, "barrel_axis", _unit(self.barrel_axis, "tool.barrel_axis"))
        object.__setattr__(self, "grip_position", _vec(self.grip_position, 3, "tool.grip_frame.position"))
        q = _vec(self.grip_orientation, 4, "tool.grip_frame.orientation")
        n = float(np.linalg.norm(q))
        if abs(n - 1.0) > DIRECTION_TOL:
            raise ValueError(f"tool.grip_frame.orientation must be a unit quaternion xyzw, got {list(q)}")
        object.__setattr__(self, "grip_orientation", q)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ToolSpec":
        data = dict(data)
        unknown = sorted(set(data) - {"muzzle", "barrel_axis", "grip_frame"})
        if unknown:
            raise ValueError(f"unknown [tool] keys {unknown}; allowed: ['barrel_axis', 'grip_frame', 'muzzle']")
        for k in ("muzzle", "barrel_axis", "grip_frame"):
            if k not in data:
                raise ValueError(f"[tool] is missing {k!r}")
        grip = data["grip_frame"]
        if not isinstance(grip, Mapping) or "position" not in grip:
            raise ValueError(f"tool.grip_frame must be {{position = [...], orientation = [...]}}, got {grip!r}")
        return cls(muzzle=data["muzzle"], barrel_axis=data["barrel_axis"], grip_position=grip["position"],
                   grip_orientation=grip.get("orientation", (0.0, 0.0, 0.0, 1.0)))


#: docs/shooting.md target: the centre solid circle has radius 2 mm (score 10), each ring 2 mm wider.
TARGET_RING_PITCH_M = 0.002
TARGET_RINGS = 10


@dataclass(frozen=True)
class TargetSpec:
    """A 10-ring paper target on a board, in the object frame.

    centre
        (3,) m, the centre of the rings (on the board's face).
    normal
        (3,) unit, out of the target face (toward the shooter).
    up
        (3,) unit, perpendicular to ``normal``: the target's "12 o'clock".
    ring_pitch_m, rings
        docs/shooting.md: ring k (score 11 − k) reaches radius k · 2 mm; beyond ``rings · pitch`` scores 0.
    """

    centre: tuple[float, float, float]
    normal: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    ring_pitch_m: float = TARGET_RING_PITCH_M
    rings: int = TARGET_RINGS

    def __post_init__(self):
        object.__setattr__(self, "centre", _vec(self.centre, 3, "target.centre"))
        object.__setattr__(self, "normal", _unit(self.normal, "target.normal"))
        object.__setattr__(self, "up", _unit(self.up, "target.up"))
        dot = float(np.dot(self.normal, self.up))
        if abs(dot) > DIRECTION_TOL:
            raise ValueError(f"target.up must be perpendicular to target.normal, got dot = {dot:.6g}")
        object.__setattr__(self, "ring_pitch_m", _number(self.ring_pitch_m, "target.ring_pitch_m", 0.0, 1.0,
                                                         lo_open=True))
        if isinstance(self.rings, bool) or not isinstance(self.rings, int) or not (1 <= self.rings <= 100):
            raise ValueError(f"target.rings must be an integer in [1, 100], got {self.rings!r}")

    @property
    def radius_m(self) -> float:
        """Outer radius of the scoring area (20 mm for the shipped target)."""
        return self.ring_pitch_m * self.rings

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TargetSpec":
        allowed = {"centre", "normal", "up", "ring_pitch_m", "rings"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ValueError(f"unknown [target] keys {unknown}; allowed: {sorted(allowed)}")
        for k in ("centre", "normal"):
            if k not in data:
                raise ValueError(f"[target] is missing {k!r}")
        return cls(**dict(data))


# -- the object spec ------------------------------------------------------------------------------
@dataclass(frozen=True)
class ObjectSpec:
    """One object: its geometry source, scale and material.

    name
        Identifier (shipped spec name, file stem, or pybullet_data name).
    mesh
        Absolute path of the closed mesh (obj, stl, ply, glb, off) in the object frame before scaling.
        Its frame is the object frame: positions given to :func:`~vgrasp.objects.body.load_object`
        place this origin.
    scale
        (3,) per-axis scale applied to ``mesh`` (and ``collision``), e.g. 1e-3 for a mesh in mm.
    material
        :class:`Material`.
    collision
        Optional absolute path of a mesh whose ``o``/``g`` groups are convex parts (a decomposition
        made elsewhere: by construction, CoACD, …). ``None`` = decide automatically (docs/objects.md).
    visual
        Optional mesh used only for drawing (e.g. a textured mesh); physics and geometry ignore it.
    tool, target
        Optional :class:`ToolSpec` / :class:`TargetSpec` (gun / target board).
    notes
        Free text.
    source
        Where the spec came from (spec file, mesh path, ``pybullet_data:NAME``); informational.
    """

    name: str
    mesh: Path
    material: Material
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    collision: Path | None = None
    visual: Path | None = None
    tool: ToolSpec | None = None
    target: TargetSpec | None = None
    notes: str = ""
    source: str = field(default="", compare=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not NAME_PATTERN.match(self.name):
            raise ValueError(f"object name must be letters/digits/_.-/, got {self.name!r}")
        for attr in ("mesh", "collision", "visual"):
            value = getattr(self, attr)
            if value is None:
                if attr == "mesh":
                    raise ValueError("object mesh is required, got None")
                continue
            p = Path(value)
            if attr != "visual" and p.suffix.lower() not in MESH_SUFFIXES:
                raise ValueError(f"object {attr} must be one of {list(MESH_SUFFIXES)}, got {str(value)!r}")
            object.__setattr__(self, attr, p)
        if not isinstance(self.material, Material):
            raise ValueError(f"object material must be a Material, got {self.material!r}")
        s = self.scale
        if isinstance(s, (int, float)) and not isinstance(s, bool):
            s = (s, s, s)
        s = _vec(s, 3, "object scale")
        lo, hi = SCALE_RANGE
        if not all(lo <= abs(x) <= hi and x > 0 for x in s):
            raise ValueError(f"object scale must be positive, in [{lo}, {hi}], got {list(s)}")
        object.__setattr__(self, "scale", s)
        if self.tool is not None and not isinstance(self.tool, ToolSpec):
            raise ValueError(f"object tool must be a ToolSpec, got {self.tool!r}")
        if self.target is not None and not isinstance(self.target, TargetSpec):
            raise ValueError(f"object target must be a TargetSpec, got {self.target!r}")
        if not isinstance(self.notes, str):
            raise ValueError(f"object notes must be a string, got {self.notes!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: Path, *, source: str = "") -> "ObjectSpec":
        """Build from a parsed spec TOML; relative paths are taken relative to ``base_dir``."""
        allowed = {"name", "mesh", "collision", "visual", "scale", "material", "tool", "target", "notes"}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ValueError(f"unknown keys {unknown}; allowed: {sorted(allowed)}")
        for k in ("name", "mesh", "material"):
            if k not in data:
                raise ValueError(f"missing required key {k!r}")
        if not isinstance(data["material"], Mapping):
            raise ValueError(f"[material] must be a table, got {data['material']!r}")

        def path(key):
            value = data.get(key)
            if value is None:
                return None
            if not isinstance(value, str) or not value:
                raise ValueError(f"{key} must be a file name, got {value!r}")
            return (base_dir / value).resolve()

        return cls(
            name=data["name"],
            mesh=path("mesh"),
            collision=path("collision"),
            visual=path("visual"),
            scale=data.get("scale", 1.0),
            material=_material(data["material"]),
            tool=ToolSpec.from_dict(data["tool"]) if "tool" in data else None,
            target=TargetSpec.from_dict(data["target"]) if "target" in data else None,
            notes=data.get("notes", ""),
            source=source,
        )


def _material(table_: Mapping) -> Material:
    try:
        return Material.from_dict(table_)
    except ConfigError as exc:
        raise exc.within("material") from None


def load_spec(path) -> ObjectSpec:
    """Read one spec TOML file.

    Raises
    ------
    InputError
        The file is missing, is not TOML, has unknown/missing/invalid keys, or names a mesh file
        that does not exist. One line, naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such object spec file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    try:
        spec = ObjectSpec.from_dict(data, path.resolve().parent, source=str(path))
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None
    for attr in ("mesh", "collision", "visual"):
        p = getattr(spec, attr)
        if p is not None and not p.is_file():
            raise InputError(f"{path}: {attr} file {p} does not exist")
    return spec
