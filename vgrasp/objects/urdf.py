"""URDF in and out: read the geometry of a rigid single-link URDF; write the URDF of a cache entry."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InputError

#: Origins within this of zero count as identity (URDF files write "0 0 0" or tiny round-off).
ORIGIN_TOL = 1e-9


@dataclass(frozen=True)
class UrdfGeometry:
    """The geometry a rigid URDF describes: its collision mesh (or visual mesh if it has none)."""

    name: str
    mesh: Path
    scale: tuple[float, float, float]
    visual: Path | None


def _floats(text: str | None, n: int, default: float, label: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError:
        raise InputError(f"{label}: expected {n} numbers, got {text!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{label}: expected {n} finite numbers, got {text!r}")
    return vals


def _mesh_of(element: ET.Element, base: Path, label: str) -> tuple[Path, tuple[float, float, float]] | None:
    geom = element.find("geometry")
    if geom is None or len(geom) == 0:
        return None
    shape = geom[0]
    if shape.tag != "mesh":
        raise InputError(f"{label}: only <mesh> geometry is supported, got <{shape.tag}>")
    origin = element.find("origin")
    if origin is not None:
        xyz = _floats(origin.get("xyz"), 3, 0.0, f"{label}: origin xyz")
        rpy = _floats(origin.get("rpy"), 3, 0.0, f"{label}: origin rpy")
        if not all(abs(x) <= ORIGIN_TOL for x in xyz + rpy):  # a NaN is not identity either
            raise InputError(f"{label}: a mesh <origin> other than identity is not supported, got "
                             f"xyz={list(xyz)} rpy={list(rpy)}")
    filename = shape.get("filename")
    if not filename:
        raise InputError(f"{label}: <mesh> without a filename")
    if "://" in filename:
        raise InputError(f"{label}: URI mesh filenames are not supported, got {filename!r}")
    scale = _floats(shape.get("scale"), 3, 1.0, f"{label}: mesh scale")
    return (base / filename).resolve(), scale  # type: ignore[return-value]


def read_urdf_geometry(path) -> UrdfGeometry:
    """The mesh geometry of a rigid, single-link URDF.

    The collision ``<mesh>`` (one element) is the object's geometry; the visual mesh, if any, is kept
    for drawing. Mass, inertia and contact values in the file are *not* used: the object's material
    density gives mass and inertia, the material gives μ and restitution (docs/objects.md).

    Raises
    ------
    InputError
        Not XML, not exactly one link, no mesh, primitives, non-identity origins, URIs.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such URDF file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise InputError(f"{path}: root element must be <robot>, got <{root.tag}>")
    links = root.findall("link")
    if len(links) != 1:
        raise InputError(f"{path}: a rigid object needs exactly one <link>, got {len(links)}")
    base = path.resolve().parent
    link = links[0]
    collisions = [m for c in link.findall("collision") if (m := _mesh_of(c, base, str(path))) is not None]
    visuals = [m for v in link.findall("visual") if (m := _mesh_of(v, base, str(path))) is not None]
    if len(collisions) > 1:
        raise InputError(f"{path}: {len(collisions)} <collision> meshes; only one is supported")
    source = collisions[0] if collisions else (visuals[0] if visuals else None)
    if source is None:
        raise InputError(f"{path}: no <collision> or <visual> mesh")
    mesh, scale = source
    if not mesh.is_file():
        raise InputError(f"{path}: mesh file {mesh} does not exist")
    visual = None
    if visuals and visuals[0][1] == scale and visuals[0][0].is_file():
        visual = visuals[0][0]
    return UrdfGeometry(name=root.get("name") or path.stem, mesh=mesh, scale=scale, visual=visual)


# -- writing ----------------------------------------------------------------------------------
def rotation_to_rpy(r: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    r = np.asarray(r, dtype=float)
    sp = -r[2, 0]
    if abs(sp) >= 1.0 - 1e-12:  # gimbal lock: roll and yaw share one axis; put it all in yaw
        pitch = math.copysign(math.pi / 2, sp)
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    else:
        pitch = math.asin(sp)
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def _f(x: float) -> str:
    return repr(float(x))


def object_urdf(*, name: str, mass: float, com, principal_axes, principal_moments, friction: float,
                restitution: float, collision_file: str, visual_file: str,
                visual_scale=(1.0, 1.0, 1.0), rgba=(0.7, 0.7, 0.7, 1.0)) -> str:
    """URDF text of a one-link rigid object.

    The link frame is the object (mesh) frame. The inertial frame sits at the COM (``com``, m) with
    its axes along the principal axes, so the inertia is diagonal (``principal_moments``, kg·m²).
    PyBullet reports base poses in that inertial frame: use ObjectBody.pose() for the object frame.
    """
    roll, pitch, yaw = rotation_to_rpy(principal_axes)
    ix, iy, iz = (max(float(m), 0.0) for m in principal_moments)
    cx, cy, cz = (float(c) for c in com)
    sx, sy, sz = visual_scale
    return (
        '<?xml version="1.0"?>\n'
        f"<robot name={quoteattr(name)}>\n"
        '  <link name="object">\n'
        "    <contact>\n"
        f'      <lateral_friction value="{_f(friction)}"/>\n'
        f'      <restitution value="{_f(restitution)}"/>\n'
        "    </contact>\n"
        "    <inertial>\n"
        f'      <origin xyz="{_f(cx)} {_f(cy)} {_f(cz)}" rpy="{_f(roll)} {_f(pitch)} {_f(yaw)}"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(ix)}" ixy="0" ixz="0" iyy="{_f(iy)}" iyz="0" izz="{_f(iz)}"/>\n'
        "    </inertial>\n"
        "    <visual>\n"
        f'      <geometry><mesh filename={quoteattr(visual_file)} scale="{_f(sx)} {_f(sy)} {_f(sz)}"/></geometry>\n'
        f'      <material name="c"><color rgba="{" ".join(_f(c) for c in rgba)}"/></material>\n'
        "    </visual>\n"
        "    <collision>\n"
        f"      <geometry><mesh filename={quoteattr(collision_file)}/></geometry>\n"
        "    </collision>\n"
        "  </link>\n"
        "</robot>\n"
    )
