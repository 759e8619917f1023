"""Seed 000's tabletop pick-and-place (§IV): a PR2 gripper moves a pepper shaker onto a tray.

Scene (:class:`TabletopScene`): a static table, the object to move — by default the shipped
``objects/pepper_shaker.toml``, any object :func:`vgrasp.objects.resolve_object` accepts via
:attr:`TabletopConfig.object_name`, loaded through :func:`vgrasp.objects.load_object` (mass from the
material's density, friction from the material, the content-hashed URDF cache) — the tray, by default
the shipped ``objects/tray.toml`` (:attr:`TabletopConfig.tray_name`, loaded the same way, static; its
inner floor and rim from its mesh, :class:`TrayFit`) and PyBullet's ``pr2_gripper.urdf``: the
free-floating gripper base is held by a fixed constraint with bounded force
(:data:`TabletopConfig.gripper_max_force_n`), the two finger joints by bounded position motors at the
URDF's velocity limit. Grasping is physical: the shaker is held by friction only.

Where the operator grasps and releases comes from the object's own geometry (:class:`ObjectFit`: the
processed mesh's bounding box): the jaws close around the box centre (no lower than
``min_grasp_height_m``, where the fingers clear the table), the object stands with its lowest point on
the table and is released with its bottom ``release_clearance_m`` above the tray's inner floor (the
highest surface of the tray's mesh over its footprint centre).

The gripper executes Table II step sequences (:func:`vgrasp.gestures.actions.action_steps`) as
Cartesian moves of its tool centre point with minimum-jerk interpolation at ``gripper_speed_m_s``. A
``move_to`` step that enters or leaves the tray (the carry of ``release-right``: from the lift to the
release point) is planned over the rim (:func:`carry_waypoints`, :meth:`TabletopScene.carry_to`): a
via-point above the target at the rim's top + the held object's depth below the jaws +
:data:`CARRY_CLEARANCE_M`, then the descent — the stand-in for seed 000's planner. All three modes
execute their actions through :func:`execute_action`, so all three carry the same way.

Three control modes (seed 000 §III-A) drive it from a simulated operator
(:mod:`vgrasp.operators.tabletop_operator`) through the real recogniser (Algorithm 1 + Table II):

* **demonstration** — the operator takes each key pose and presses a command; the next Algorithm 1
  window (10 Hz × 20) is recorded. A record showing the wrong gesture marker is repeated. The action
  array is generated from the records, reviewed (a wrong array means a new demonstration) and then
  executed.
* **teleoperation** — recognition runs continuously at 20 Hz (1-s windows, seed 000: "recognition
  frequency 20Hz ... action frequency ... 1Hz"); every generated action is executed at once.
* **semi-teleoperation** — the same recognition; the gripper follows *locate* actions at once, every
  other action waits for the operator's execute command, which is given only for the intended action.

Per trial: time (s, from the operator's first movement to the end of the release or the operator
giving up), grasping error (signed mm: the shaker's shift along the gripper's closing axis during the
close, measured in physics), success (the shaker rests on the tray, within its footprint), failure cause.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pybullet

from ..configio import known_keys, load
from ..errors import InputError
from ..gestures.actions import (
    Action,
    RecognitionConfig,
    StableWindow,
    generate_actions,
    resample,
    stable_windows,
)
from ..gestures.poses import classify
from ..hand import default_hand
from ..objects import (
    ObjectBody,
    ObjectGeometry,
    ObjectSpec,
    PreparedObject,
    load_object,
    prepare_object,
    resolve_object,
)
from ..operators.scripted import min_jerk
from ..operators.tabletop_operator import HandStream, MotionTiming, OperatorNoise
from ..sim.world import Sim, SimConfig
from ..units import mat_to_quat, quat_to_mat

MODES: tuple[str, ...] = ("demonstration", "teleoperation", "semi-teleoperation")
CAUSES: tuple[str, ...] = ("misrecognition", "trajectory")

#: Gripper orientation (columns = gripper x (pointing), y (closing axis), z in world) per gripper pose.
#: The PR2 gripper points along its +x, its jaws close along its y. PR / RG: approach moving right;
#: PL / LG: moving left; PF / PB / HG (Table II's top grasp "PF → move down → HG"): pointing down;
#: PH: pointing forward, jaws closing horizontally; HpP / HP: pointing forward, jaws closing vertically.
GRIPPER_POSES: dict[str, np.ndarray] = {
    "PR": np.eye(3),
    "PL": np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]]),
    "PF": np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]),
    "PH": np.array([[0, -1.0, 0], [1.0, 0, 0], [0, 0, 1.0]]),
    "HpP": np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]]),
}
for _g, _a in (("RG", "PR"), ("LG", "PL"), ("PB", "PF"), ("HG", "PF"), ("HP", "HpP")):
    GRIPPER_POSES[_g] = GRIPPER_POSES[_a]
#: Table II's short moves in world axes (x right, y away from the operator, z up).
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "up": (0, 0, 1.0), "down": (0, 0, -1.0), "right": (1.0, 0, 0), "left": (-1.0, 0, 0),
    "forward": (0, 1.0, 0), "backward": (0, -1.0, 0),
}
#: PR2 gripper finger joints in pr2_gripper.urdf (revolute, 0 = closed, 0.548 rad = fully open).
FINGER_JOINTS = (0, 2)
#: The URDF gives every link an inertia of 1 kg·m², which makes 0.1-kg fingers absurdly sluggish;
#: replaced by this diagonal (a 0.1-kg, ~10-cm finger: m·L²/12 ≈ 1e-4 kg·m²).
FINGER_INERTIA = (1e-4, 1e-4, 1e-4)
BASE_INERTIA = (2e-3, 2e-3, 2e-3)  # 0.5-kg, 20-cm pole
#: Small spinning / rolling friction so a toppled shaker does not roll forever (``load_object`` sets 0, as
#: PyBullet's default; the lateral friction and restitution stay the material's).
SHAKER_SPINNING_FRICTION = 1e-3
SHAKER_ROLLING_FRICTION = 1e-4
#: Fingers are never judged "stopped" before this time (s): they start at rest.
FINGER_MIN_MOVE_S = 0.1
#: A shaker tilted less than this (degrees) still stands (the operator can grasp it again).
UPRIGHT_MAX_DEG = 10.0
#: Vertical clearance (m) the carry keeps between the held object's lowest point and the tray's rim top
#: where it passes over the rim (:func:`carry_waypoints`). The via-point's height already holds the
#: operator's positioning error of the grasp: the carry depth is the TCP's height above the table at the
#: close (the object stood on the table; :meth:`TabletopScene.carry_depth`). What it does not know is how
#: the object then sits in the jaws. Measured with a per-step probe over the 197 carries of a held shaker
#: in the seed 0 / 1 / 2 studies (20 trials per mode each): its lowest point hangs within 1.6 mm of that
#: estimate, except where a grasp taken ~12 mm too deep and ~5 mm low tilts it in the jaws (the
#: fingertip's angled collision box): 6.4 and 7.1 mm lower. 15 mm is twice that (judgement); it keeps
#: the carry at about the lift's height (a 48-mm grasp lifted 50 mm; the via-point 25 + 48 + 15 mm above
#: the table) and left ≥ 9.8 mm between the shaker and the rim's top in those 197 carries.
CARRY_CLEARANCE_M = 0.015
#: Barycentric tolerance of :func:`surface_heights`: a line exactly on a shared edge hits both triangles.
_BARY_TOL = 1e-9
#: Twice the x/y-projected area (m²) below which a face counts as vertical (a 1-µm × 1-µm triangle).
_DEGENERATE_AREA = 1e-12


@dataclass(frozen=True)
class TabletopConfig:
    """Scene, gripper, mapping and timing of the tabletop task (TOML-loadable, SI units)."""

    # -- scene (seed 000 Fig 4: a pepper shaker and a tray on a table) ----------------------------
    table_top_z: float = 0.75  # a common table height (m)
    table_half: tuple[float, float, float] = (0.45, 0.45, 0.02)
    table_center_xy: tuple[float, float] = (0.0, 0.1)
    table_friction: float = 0.5  # wood-like (judgement)
    #: the object moved: a shipped spec name, a spec TOML / mesh / URDF path or a pybullet_data name
    #: (vgrasp.objects.resolve_object); default the shipped pepper shaker of seed 000 Fig 4. Its mass
    #: comes from its material's density, its friction (pair coefficient with the gripper's 1.0, SPEC §7
    #: product rule) from its material, its grasp and release heights from its bounding box.
    object_name: str = "pepper_shaker"
    shaker_xy: tuple[float, float] = (0.0, 0.0)  # the object's footprint centre: "the initial positions have been marked in the table"
    #: the tray, resolved like ``object_name``; default the shipped ``objects/tray.toml`` (a 260 × 180 ×
    #: 25 mm polypropylene serving tray; seed 000 Fig 4's scene has a tray, its size is not given). Its footprint, inner floor height and rim
    #: come from its mesh (:class:`TrayFit`); it stands upright with its lowest point on the table.
    tray_name: str = "tray"
    tray_xy: tuple[float, float] = (0.0, 0.25)  # the tray's footprint centre, 25 cm in front of the shaker (judgement)
    #: static tray (the default): it is the fixed target of the task, sitting on the table, never moved in
    #: seed 000; a free 305-g tray at the tray–table pair friction (0.35 × 0.5) would be shoved by the
    #: 60-N gripper whenever a carry clips its rim. False: a free body with its own mass resting on the table.
    tray_fixed: bool = True
    release_clearance_m: float = 0.01  # the operator aims the shaker's bottom this far above the tray floor
    initial_settle_s: float = 0.2  # physics time for the shaker to settle before a trial
    # -- gripper ----------------------------------------------------------------------------------
    #: tool centre point in the gripper base frame (m): between the fingertip pads of pr2_gripper.urdf
    #: (tips span x ≈ 0.27–0.32 m, jaw centre y ≈ +0.005 m at the opening used; measured on the URDF)
    tcp_offset: tuple[float, float, float] = (0.295, 0.005, 0.0)
    gripper_max_force_n: float = 60.0  # bounded base constraint (judgement: ~6× the gripper's weight)
    finger_torque_nm: float = 0.6  # bounded finger motors: ~5 N at the 0.11-m fingertip (judgement)
    finger_speed_rad_s: float = 0.5  # pr2_gripper.urdf joint velocity limit
    open_rad: float = 0.5  # jaw opening used for "open": ~8 cm between the pads (URDF max 0.548)
    close_timeout_s: float = 1.5  # a close ends when the fingers stop, at the latest after this
    finger_stop_rad_s: float = 0.01  # "fingers stopped" speed
    gripper_speed_m_s: float = 0.1  # mean TCP speed of a Cartesian move (judgement: a careful PR2 arm)
    gripper_turn_rad_s: float = 1.0  # mean turn rate of a reorientation
    gripper_min_move_s: float = 0.3
    settle_s: float = 0.15  # after each move
    approach_m: float = 0.06  # Table II's short moves (move right / left / forward / backward / down)
    #: lowest grasp height above the table (m) for the side grasp: the PR2 proximal finger links reach
    #: 30.6 mm below the TCP (getAABB of pr2_gripper.urdf links 0 and 2, pointing sideways, open or
    #: closed) + ~4 mm clearance (judgement). Objects whose bounding-box centre is lower are grasped here.
    min_grasp_height_m: float = 0.035
    lift_m: float = 0.05  # Table II's "move up"
    # -- mapping (seed 000 eq 1, with an identity rotation: frames are already in world axes) -----
    map_scale: float = 1.0  # k of eq 1
    leap_ref: tuple[float, float, float] = (0.0, 0.0, 0.20)  # palm 20 cm above the sensor ...
    robot_ref: tuple[float, float, float] = (-0.15, 0.0, 0.95)  # ... maps to this TCP position (m): the rest pose, 15 cm left of and 20 cm above the table top
    # -- operator ---------------------------------------------------------------------------------
    side: str = "right"
    #: the human's positioning error σ per axis (m) when the view is clear (demonstration: small
    #: markers in rviz, seed 000 Fig 6a) ...
    positioning_sigma_clear_m: float = 0.003
    #: ... and when the gripper itself occludes the target (teleoperation, semi-teleoperation, Fig 6b).
    #: Both are judgements (a few mm of visually guided positioning through a 2-D screen view).
    positioning_sigma_occluded_m: float = 0.006
    reaction_s: float = 0.3  # seeing an event and acting on it (simple reaction time ~0.2–0.3 s)
    command_s: float = 0.5  # sending a manual command (reach the key and press)
    settle_hand_s: float = 0.3  # the operator steadies the hand before a command
    review_s_per_action: float = 1.0  # demonstration: reading one entry of the action array
    max_records: int = 3  # demonstration: attempts per key pose
    max_demonstrations: int = 2
    max_wait_s: float = 6.0  # tele/semi: give up waiting for an intended action after this
    max_retries: int = 2  # tele/semi: re-performing a gesture that was not recognised
    max_recoveries: int = 1  # teleoperation: starting over after an undesired action left the shaker standing
    end_settle_s: float = 1.0  # physics time after the last action before success is judged
    # -- recognition --------------------------------------------------------------------------------
    demo_rate_hz: float = 10.0  # seed 000 §II-B
    tele_rate_hz: float = 20.0  # seed 000 §III-A teleoperation: 20 Hz recognition, 1 action/s

    def __post_init__(self):
        for name in ("object_name", "tray_name"):
            v = getattr(self, name)
            if not (isinstance(v, str) and v.strip()):
                raise ValueError(f"{name} must be a non-empty object name or path, got {v!r}")
        if not isinstance(self.tray_fixed, bool):
            raise TypeError(f"tray_fixed must be true or false, got {self.tray_fixed!r}")
        pos = ("gripper_max_force_n", "finger_torque_nm",
               "finger_speed_rad_s", "open_rad", "close_timeout_s", "gripper_speed_m_s", "gripper_turn_rad_s",
               "gripper_min_move_s", "approach_m", "lift_m", "map_scale", "demo_rate_hz", "tele_rate_hz",
               "max_wait_s", "min_grasp_height_m", "initial_settle_s")
        for name in pos:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("positioning_sigma_clear_m", "positioning_sigma_occluded_m", "reaction_s", "command_s",
                     "settle_hand_s", "review_s_per_action", "settle_s", "end_settle_s", "finger_stop_rad_s",
                     "release_clearance_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if not self.open_rad <= 0.548:
            raise ValueError(f"open_rad must be <= 0.548 (the URDF limit), got {self.open_rad}")
        if self.side not in ("right", "left"):
            raise ValueError(f"side must be 'right' or 'left', got {self.side!r}")
        for name in ("max_records", "max_demonstrations"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
        for name in ("max_retries", "max_recoveries"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be an integer >= 0, got {getattr(self, name)!r}")
        for name, n in (("table_half", 3), ("table_center_xy", 2), ("shaker_xy", 2), ("tray_xy", 2),
                        ("tcp_offset", 3), ("leap_ref", 3), ("robot_ref", 3)):
            v = getattr(self, name)
            if len(v) != n or not all(math.isfinite(float(x)) for x in v):
                raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))

    @classmethod
    def from_toml(cls, path: str | Path) -> TabletopConfig:
        return load(path, lambda d: cls(**known_keys(cls, d)), what="tabletop config")

    # derived positions ------------------------------------------------------------------------------
    def shaker_center(self, fit: ObjectFit) -> np.ndarray:
        """(3,) m: the object's bounding-box centre in world when it stands at its marked start position."""
        return np.array([*self.shaker_xy, self.table_top_z + fit.centre_height])

    def grasp_height(self, fit: ObjectFit) -> float:
        """m above the object's lowest point where the jaws close: its bounding-box centre, or
        ``min_grasp_height_m`` when that is lower (the fingers would hit the table)."""
        return max(fit.centre_height, self.min_grasp_height_m)

    def grasp_point(self, fit: ObjectFit, shaker_center=None) -> np.ndarray:
        """(3,) m in world: where the operator puts the TCP to grasp the upright object whose bounding-box
        centre is ``shaker_center`` (default: at its marked start position)."""
        centre = self.shaker_center(fit) if shaker_center is None else np.asarray(shaker_center, dtype=float)
        return centre + np.array([0.0, 0.0, self.grasp_height(fit) - fit.centre_height])

    def shaker_origin(self, fit: ObjectFit) -> np.ndarray:
        """(3,) m: where the object frame goes so that its lowest point is on the table top and its
        bounding-box centre over ``shaker_xy`` (object upright, identity orientation)."""
        return self.shaker_center(fit) - fit.centre

    def tray_origin(self, tray: TrayFit) -> np.ndarray:
        """(3,) m: where the tray's object frame goes so that its lowest point is on the table top and its
        footprint centre over ``tray_xy`` (upright, identity orientation)."""
        return np.array([*(np.asarray(self.tray_xy) - tray.footprint_centre),
                         self.table_top_z - float(tray.bounds[0, 2])])

    def tray_release_tcp(self, fit: ObjectFit, tray: TrayFit) -> np.ndarray:
        """Where the operator wants the TCP to release: over the tray's footprint centre, the object's
        bottom ``release_clearance_m`` above the tray's inner floor (:attr:`TrayFit.floor_height`; the
        jaws hold the object :meth:`grasp_height` above its bottom)."""
        return np.array([*self.tray_xy, self.table_top_z + tray.floor_height + self.grasp_height(fit)
                         + self.release_clearance_m])

    def to_robot(self, palm) -> np.ndarray:
        """Eq 1 mapping: palm position (device space, world axes, m) → TCP target (m)."""
        return np.asarray(self.robot_ref) + self.map_scale * (np.asarray(palm, dtype=float) - self.leap_ref)

    def to_hand(self, tcp) -> np.ndarray:
        """Inverse of :meth:`to_robot`."""
        return np.asarray(self.leap_ref) + (np.asarray(tcp, dtype=float) - self.robot_ref) / self.map_scale


@dataclass(frozen=True, eq=False)
class ObjectFit:
    """What the task takes from the object's geometry: its processed mesh's bounding box.

    spec
        The resolved object.
    bounds
        (2, 3) m, the object-frame axis-aligned bounding box of the processed mesh (min, max).
    mass
        kg, density × volume (the cache entry's).
    method
        How its collision parts were made (``hull``, ``parts-file``, ...).
    """

    spec: ObjectSpec
    bounds: np.ndarray
    mass: float
    method: str

    @classmethod
    def from_prepared(cls, spec: ObjectSpec, prepared: PreparedObject) -> ObjectFit:
        return cls(spec=spec, bounds=np.asarray(prepared.bounds, dtype=float).copy(), mass=float(prepared.mass),
                   method=prepared.method)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def centre(self) -> np.ndarray:
        """(3,) m, the bounding-box centre in the object frame: where the jaws close."""
        return (self.bounds[0] + self.bounds[1]) / 2

    @property
    def size(self) -> np.ndarray:
        """(3,) m, the bounding box's extents along the object axes."""
        return self.bounds[1] - self.bounds[0]

    @property
    def centre_height(self) -> float:
        """m, the bounding-box centre's height above the object's lowest point (half the box height)."""
        return float(self.centre[2] - self.bounds[0, 2])

    def summary(self) -> dict:
        """JSON-ready: name, material, friction, density, mass (kg), size (mm), collision method."""
        m = self.spec.material
        return {"name": self.name, "material": m.name, "friction": m.friction, "density": m.density,
                "mass_kg": self.mass, "size_mm": [round(float(v) / 1e-3, 3) for v in self.size],
                "collision": self.method}


def object_fit(config: TabletopConfig | str | ObjectSpec, sim: Sim | None = None) -> ObjectFit:
    """The :class:`ObjectFit` of a config's object (or of a name / path / spec) without loading it.

    Builds or finds the object's cache entry (:func:`vgrasp.objects.prepare_object`); a mesh that needs
    V-HACD is decomposed in ``sim`` or, when none is given, in a temporary DIRECT :class:`Sim`.

    Raises
    ------
    InputError
        An unknown object or a bad file (one line, from :func:`vgrasp.objects.resolve_object`).
    """
    return ObjectFit.from_prepared(*_prepared(config.object_name if isinstance(config, TabletopConfig) else config,
                                              sim))


def _prepared(name: str | ObjectSpec, sim: Sim | None) -> tuple[ObjectSpec, PreparedObject]:
    """Resolve ``name`` and build or find its cache entry (V-HACD, if needed, in ``sim`` or a temporary
    DIRECT :class:`Sim`)."""
    spec = resolve_object(name)
    if sim is not None:
        return spec, prepare_object(spec, sim=sim)
    with Sim(SimConfig()) as tmp:
        return spec, prepare_object(spec, sim=tmp)


def surface_heights(vertices, faces, xy) -> np.ndarray:
    """Heights (m) where the vertical line through ``xy`` crosses a triangle mesh's surface.

    Parameters
    ----------
    vertices
        (V, 3) m.
    faces
        (F, 3) vertex indices.
    xy
        (2,) m, the line's position.

    Returns
    -------
    (K,) z values, ascending; a line through an edge or vertex may list a height more than once.
    Vertical faces (no extent in x/y) are skipped.
    """
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces, dtype=int)]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    d = np.asarray(xy, dtype=float) - a[:, :2]
    den = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    flat = np.abs(den) > _DEGENERATE_AREA
    den = np.where(flat, den, 1.0)
    u = (d[:, 0] * e2[:, 1] - e2[:, 0] * d[:, 1]) / den
    v = (e1[:, 0] * d[:, 1] - d[:, 0] * e1[:, 1]) / den
    hit = flat & (u >= -_BARY_TOL) & (v >= -_BARY_TOL) & (u + v <= 1.0 + _BARY_TOL)
    return np.sort(a[hit, 2] + u[hit] * e1[hit, 2] + v[hit] * e2[hit, 2])


def floor_z(name: str, mesh) -> float:
    """m, object-frame height of a tray's inner floor: the highest surface of ``mesh`` (a trimesh, object
    frame) over its bounding box's x/y centre.

    Raises
    ------
    InputError
        No surface there (a ring or frame without a floor), naming ``name``.
    """
    centre = np.asarray(mesh.bounds, dtype=float).mean(axis=0)
    z = surface_heights(mesh.vertices, mesh.faces, centre[:2])
    if z.size == 0:
        raise InputError(f"tray {name!r}: its mesh has no floor over its footprint centre "
                         f"({centre[0]:.3f}, {centre[1]:.3f}) m; a tray needs one")
    return float(z[-1])


@dataclass(frozen=True, eq=False)
class TrayFit:
    """What the task takes from the tray's geometry (its processed mesh, object frame).

    object
        Its :class:`ObjectFit` (spec, bounding box, mass, collision method).
    floor_z
        m, object-frame height of the inner floor: the highest surface of the mesh over the footprint
        centre (the bounding box's x/y centre), where the object is released.
    """

    object: ObjectFit
    floor_z: float

    @classmethod
    def from_prepared(cls, spec: ObjectSpec, prepared: PreparedObject) -> TrayFit:
        """Raises :class:`InputError` if the mesh has no surface over its footprint centre (a ring)."""
        mesh = prepared.mesh()
        return cls(object=ObjectFit.from_prepared(spec, prepared), floor_z=floor_z(spec.name, mesh))

    @property
    def name(self) -> str:
        return self.object.name

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) m, the object-frame bounding box (min, max)."""
        return self.object.bounds

    @property
    def footprint_centre(self) -> np.ndarray:
        """(2,) m, the bounding box's x/y centre in the object frame."""
        return self.object.centre[:2]

    @property
    def half_xy(self) -> np.ndarray:
        """(2,) m, half the footprint (the bounding box's outer x/y extents / 2)."""
        return self.object.size[:2] / 2

    @property
    def floor_height(self) -> float:
        """m, the inner floor's height above the tray's lowest point (for the shipped tray its floor
        thickness, 5 mm)."""
        return float(self.floor_z - self.bounds[0, 2])

    @property
    def rim_height(self) -> float:
        """m, how far the tray's highest point (its rim) rises above the inner floor (shipped: 20 mm)."""
        return float(self.bounds[1, 2] - self.floor_z)

    def summary(self, fixed: bool) -> dict:
        """JSON-ready: :meth:`ObjectFit.summary` plus ``floor_mm`` (inner floor above the tray's bottom),
        ``rim_mm`` (rim above the floor) and ``fixed`` (static body)."""
        return {**self.object.summary(), "floor_mm": round(self.floor_height / 1e-3, 3),
                "rim_mm": round(self.rim_height / 1e-3, 3), "fixed": bool(fixed)}


def tray_fit(config: TabletopConfig | str | ObjectSpec, sim: Sim | None = None) -> TrayFit:
    """The :class:`TrayFit` of a config's tray (or of a name / path / spec) without loading it.

    The floor is looked for on the geometry-only mesh first, so a mesh without one is refused before its
    cache entry is built (a concave mesh would go through V-HACD first: 37 s for a 160-mm ring, measured).

    Raises
    ------
    InputError
        An unknown object, a bad file, or a mesh without a floor over its footprint centre.
    """
    spec = resolve_object(config.tray_name if isinstance(config, TabletopConfig) else config)
    floor_z(spec.name, ObjectGeometry.from_spec(spec).mesh)
    return TrayFit.from_prepared(*_prepared(spec, sim))


def _segment_crosses_box(p0, p1, lo, hi) -> bool:
    """Whether the 2-D segment ``p0`` → ``p1`` meets the axis-aligned box [lo, hi] (slab test)."""
    t0, t1 = 0.0, 1.0
    for a in range(2):
        d = p1[a] - p0[a]
        if abs(d) < 1e-15:
            if not lo[a] <= p0[a] <= hi[a]:
                return False
            continue
        ta, tb = sorted(((lo[a] - p0[a]) / d, (hi[a] - p0[a]) / d))
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def carry_waypoints(start, target, footprint, rim_top_z: float, depth: float, reach: float = 0.0,
                    clearance: float = CARRY_CLEARANCE_M) -> list[np.ndarray]:
    """The TCP path of a move that may carry a held object over the tray's rim.

    A move whose start or target lies over the tray's footprint, or whose straight line crosses it, but
    not both ends over it, passes over the rim at the **carry height** ``rim_top_z + depth + clearance``
    (TCP z; the held object's lowest point then ``clearance`` above the rim's top): when the start is
    lower it first rises there in place, then moves level or downward to a via-point above the target, and
    descends to the target from there. Any other move is the straight line.

    Parameters
    ----------
    start, target
        (3,) m, TCP positions in world.
    footprint
        ((2,), (2,)) m, the tray's world x/y bounding box (min, max).
    rim_top_z
        m, world height of the rim's top.
    depth
        m, how far the held object reaches below the TCP.
    reach
        m, how far the held object reaches sideways from the TCP: the footprint is grown by it.
    clearance
        m, see :data:`CARRY_CLEARANCE_M`.

    Returns
    -------
    list of (3,) m: the points to pass through after ``start``, ending with ``target``.
    """
    start, target = np.asarray(start, dtype=float), np.asarray(target, dtype=float)
    lo = np.asarray(footprint[0], dtype=float) - reach
    hi = np.asarray(footprint[1], dtype=float) + reach
    inside = [bool(np.all((lo <= p[:2]) & (p[:2] <= hi))) for p in (start, target)]
    if all(inside) or not _segment_crosses_box(start[:2], target[:2], lo, hi):
        return [target]
    z = rim_top_z + depth + clearance
    out = []
    if start[2] < z:
        out.append(np.array([start[0], start[1], z]))
    if target[2] < z:
        out.append(np.array([target[0], target[1], z]))
    return out + [target]


DEFAULT_TABLETOP = TabletopConfig()
DEFAULT_NOISE = OperatorNoise()
DEFAULT_TIMING = MotionTiming()


# ---------------------------------------------------------------------------------------------------
# physics
# ---------------------------------------------------------------------------------------------------
class TabletopScene:
    """The table, shaker, tray and PR2 gripper in a :class:`Sim` (all PyBullet calls via ``sim.client``).

    ``fit`` / ``body`` / ``shaker`` are the object's :class:`ObjectFit`, :class:`ObjectBody` and body id,
    ``tray_fit`` / ``tray_body`` / ``tray`` the tray's.
    """

    def __init__(self, sim: Sim, config: TabletopConfig = DEFAULT_TABLETOP, home_tcp=None, home_pose: str = "PR"):
        self.sim, self.cfg = sim, config
        c = sim.client
        cz = config.table_top_z - config.table_half[2]
        self.ground = sim.add_ground()
        self.table = sim.add_box(config.table_half, (*config.table_center_xy, cz), rgba=(0.6, 0.45, 0.3, 1),
                                 friction=config.table_friction)
        tray_spec, tray_prepared = _prepared(config.tray_name, sim)
        self.tray_fit = TrayFit.from_prepared(tray_spec, tray_prepared)
        self.tray_body: ObjectBody = load_object(sim, tray_spec, position=config.tray_origin(self.tray_fit).tolist(),
                                                 fixed=config.tray_fixed)
        self.tray = self.tray_body.body_id
        spec, prepared = _prepared(config.object_name, sim)
        self.fit = ObjectFit.from_prepared(spec, prepared)
        self.body: ObjectBody = load_object(sim, spec, position=config.shaker_origin(self.fit).tolist())
        self.shaker = self.body.body_id
        c.changeDynamics(self.shaker, -1, spinningFriction=SHAKER_SPINNING_FRICTION,
                         rollingFriction=SHAKER_ROLLING_FRICTION)
        self.pose = home_pose
        self.tcp = np.asarray(home_tcp if home_tcp is not None else config.to_robot(config.leap_ref), dtype=float)
        base, orn = self._base_pose(self.tcp, GRIPPER_POSES[home_pose])
        self.gripper = c.loadURDF("pr2_gripper.urdf", base, orn)
        c.changeDynamics(self.gripper, -1, localInertiaDiagonal=BASE_INERTIA)
        for j in range(c.getNumJoints(self.gripper)):
            c.changeDynamics(self.gripper, j, localInertiaDiagonal=FINGER_INERTIA)
        for j in FINGER_JOINTS:
            c.resetJointState(self.gripper, j, config.open_rad)
        self.aperture = config.open_rad
        self.close_tcp: np.ndarray | None = None  # the TCP where the jaws last closed (carry_depth)
        self._drive_fingers(config.open_rad)
        self.cid = c.createConstraint(self.gripper, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], base, [0, 0, 0, 1], orn)
        c.changeConstraint(self.cid, base, orn, maxForce=config.gripper_max_force_n)
        self.time_s = 0.0
        sim.step(self._steps(config.initial_settle_s))  # let the shaker (and a free tray) settle on the table

    # -- low level -----------------------------------------------------------------------------------
    def _base_pose(self, tcp, rot) -> tuple[list[float], list[float]]:
        base = np.asarray(tcp) - rot @ np.asarray(self.cfg.tcp_offset)
        return base.tolist(), mat_to_quat(rot).tolist()

    def _drive_fingers(self, target: float) -> None:
        c = self.sim.client
        for j in FINGER_JOINTS:
            c.setJointMotorControl2(self.gripper, j, pybullet.POSITION_CONTROL, targetPosition=target,
                                    force=self.cfg.finger_torque_nm, maxVelocity=self.cfg.finger_speed_rad_s)

    def _set_target(self, tcp, rot) -> None:
        base, orn = self._base_pose(tcp, rot)
        self.sim.client.changeConstraint(self.cid, base, orn, maxForce=self.cfg.gripper_max_force_n)

    def _steps(self, seconds: float) -> int:
        return max(1, math.ceil(seconds / self.sim.config.timestep_s))

    def _run(self, seconds: float) -> float:
        n = self._steps(seconds)
        self.sim.step(n)
        dt = n * self.sim.config.timestep_s
        self.time_s += dt
        return dt

    # -- gripper primitives (each returns its simulated duration, s) ----------------------------------
    def move_to(self, tcp, pose: str | None = None) -> float:
        """Min-jerk Cartesian move of the TCP to ``tcp`` (3,) m, reorienting to ``pose`` (slerp)."""
        return self._segment(tcp, pose) + self._run(self.cfg.settle_s)

    def move_path(self, points, pose: str | None = None) -> float:
        """Min-jerk moves through ``points`` (each (3,) m), reorienting to ``pose`` on the first one; the
        gripper settles once, at the end."""
        points = list(points)
        if not points:
            raise ValueError("move_path needs at least one point, got none")
        dur = self._segment(points[0], pose)
        for p in points[1:]:
            dur += self._segment(p, None)
        return dur + self._run(self.cfg.settle_s)

    def tray_footprint(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Where the tray stands now: its world x/y bounding box (min (2,), max (2,)) m and its rim top's
        world z (m), from the corners of its object-frame bounding box (:attr:`TrayFit.bounds`)."""
        pos, orn = self.tray_body.pose()
        b = self.tray_fit.bounds
        corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
        w = corners @ quat_to_mat(orn).T + pos
        return w[:, :2].min(axis=0), w[:, :2].max(axis=0), float(w[:, 2].max())

    def carry_depth(self) -> float:
        """m, how far a held object reaches below the TCP: the TCP's height above the table at the last
        close (the object stood on the table), or before any close :meth:`TabletopConfig.grasp_height`."""
        if self.close_tcp is not None:
            return float(self.close_tcp[2] - self.cfg.table_top_z)
        return self.cfg.grasp_height(self.fit)

    def carry_to(self, tcp, pose: str | None = None) -> float:
        """:meth:`move_to` ``tcp``, over the tray's rim at the carry height when the move enters or leaves
        the tray (:func:`carry_waypoints`: depth :meth:`carry_depth`, reach half the object's footprint)."""
        lo, hi, rim = self.tray_footprint()
        pts = carry_waypoints(self.tcp, tcp, (lo, hi), rim, self.carry_depth(), float(np.max(self.fit.size[:2])) / 2)
        return self.move_path(pts, pose)

    def _segment(self, tcp, pose: str | None) -> float:
        cfg = self.cfg
        tcp = np.asarray(tcp, dtype=float)
        pose = pose or self.pose
        r0, r1 = GRIPPER_POSES[self.pose], GRIPPER_POSES[pose]
        q0, q1 = mat_to_quat(r0), mat_to_quat(r1)
        dot = float(np.dot(q0, q1))
        if dot < 0:
            q1, dot = -q1, -dot
        angle = 2.0 * math.acos(min(1.0, dot))
        dist = float(np.linalg.norm(tcp - self.tcp))
        dur = max(cfg.gripper_min_move_s, dist / cfg.gripper_speed_m_s, angle / cfg.gripper_turn_rad_s)
        n = self._steps(dur)
        p0 = self.tcp.copy()
        for i in range(1, n + 1):
            s = float(min_jerk(i / n))
            q = _nlerp_slerp(q0, q1, s, angle)
            self._set_target(p0 + (tcp - p0) * s, quat_to_mat(q))
            self.sim.step(1)
        self.time_s += n * self.sim.config.timestep_s
        self.tcp, self.pose = tcp, pose
        return n * self.sim.config.timestep_s

    def move(self, direction: str, distance: float) -> float:
        return self.move_to(self.tcp + distance * np.asarray(DIRECTIONS[direction]), self.pose)

    def _fingers(self, target: float) -> float:
        cfg, c = self.cfg, self.sim.client
        self._drive_fingers(target)
        t, dt = 0.0, self.sim.config.timestep_s
        while t < cfg.close_timeout_s:
            self.sim.step(1)
            t += dt
            vel = max(abs(c.getJointState(self.gripper, j)[1]) for j in FINGER_JOINTS)
            if t > FINGER_MIN_MOVE_S and vel < cfg.finger_stop_rad_s:
                break
        self.time_s += t
        self.aperture = target
        return t

    def open(self) -> float:
        return self._fingers(self.cfg.open_rad)

    def close(self) -> tuple[float, float]:
        """Close the jaws; returns (duration s, the shaker's signed shift along the closing axis, mm).

        The shift is that of the object's bounding-box centre (the point the operator aims the jaws at).
        """
        before = self.shaker_position()
        self.close_tcp = self.tcp.copy()
        dur = self._fingers(0.0)
        after = self.shaker_position()
        axis = GRIPPER_POSES[self.pose][:, 1]
        return dur, float((after - before) @ axis) / 1e-3

    # -- state -----------------------------------------------------------------------------------------
    def shaker_position(self) -> np.ndarray:
        """(3,) m, the world position of the object's bounding-box centre (:attr:`ObjectFit.centre`)."""
        pos, orn = self.body.pose()
        return pos + quat_to_mat(orn) @ self.fit.centre

    def shaker_on_tray(self) -> bool:
        """The shaker touches the tray, lies within its footprint, and the gripper no longer touches it.

        "Within the footprint": the shaker's bounding-box centre, in the tray's object frame (where the
        tray stands now), lies inside the tray's x/y bounding box (:attr:`TrayFit.half_xy`).
        """
        c = self.sim.client
        pos, orn = self.tray_body.pose()
        local = quat_to_mat(orn).T @ (self.shaker_position() - pos)
        inside = bool(np.all(np.abs(local[:2] - self.tray_fit.footprint_centre) < self.tray_fit.half_xy))
        on_tray = len(c.getContactPoints(self.shaker, self.tray)) > 0
        held = len(c.getContactPoints(self.shaker, self.gripper)) > 0
        return bool(inside and on_tray and not held)

    def shaker_standing(self) -> np.ndarray | None:
        """The shaker's bounding-box centre (3,) m if it stands upright (its object z axis tilted less than
        :data:`UPRIGHT_MAX_DEG`) on the table, else None.

        The object frame, not PyBullet's inertial frame: the latter is rotated onto the principal axes,
        which for a turned shaker need not include its axis of symmetry as z.
        """
        c = self.sim.client
        _, orn = self.body.pose()
        axis = quat_to_mat(orn)[:, 2]
        upright = axis[2] > math.cos(math.radians(UPRIGHT_MAX_DEG))
        on_table = len(c.getContactPoints(self.shaker, self.table)) > 0
        return self.shaker_position() if upright and on_table else None

    def shaker_held(self) -> bool:
        c = self.sim.client
        links = {pt[3] for pt in c.getContactPoints(self.gripper, self.shaker)}  # gripper link indices
        return len(links) >= 2 and not c.getContactPoints(self.shaker, self.table)


def _nlerp_slerp(q0: np.ndarray, q1: np.ndarray, s: float, angle: float) -> np.ndarray:
    if angle < 1e-9:
        return q1
    half = angle / 2.0
    a = math.sin((1 - s) * half) / math.sin(half)
    b = math.sin(s * half) / math.sin(half)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q)


@dataclass
class Execution:
    """What executing actions did: per action (name, start s, duration s) and the grasp measurement."""

    log: list[dict] = field(default_factory=list)
    grasp_error_mm: float | None = None
    grasped: bool = False


def execute_action(scene: TabletopScene, action: Action, record: Execution) -> float:
    """Run one Table II action's steps on the gripper; returns its simulated duration (s)."""
    cfg = scene.cfg
    total = 0.0
    closed_here = False
    for step in action.steps:
        if step.kind == "move_to":
            palm = action.previous_position if step.target == "previous" else action.current_position
            if palm is None:
                continue
            total += scene.carry_to(cfg.to_robot(palm), step.pose)
        elif step.kind == "open":
            total += scene.open()
        elif step.kind == "close":
            dur, shift = scene.close()
            total += dur
            if record.grasp_error_mm is None:  # the first grasp of the trial is the measured one
                record.grasp_error_mm = shift
                closed_here = True
        elif step.kind == "move":
            dist = cfg.lift_m if step.direction == "up" else cfg.approach_m
            total += scene.move(step.direction, dist)
        else:  # pragma: no cover - action_steps only produces the kinds above
            raise ValueError(f"unknown step kind {step.kind!r}")
    if closed_here:  # after the grasp action's lift: does the gripper hold the shaker off the table?
        record.grasped = scene.shaker_held()
    return total


# ---------------------------------------------------------------------------------------------------
# the operator's script and the recogniser
# ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KeyPose:
    """One key pose of the task: the intended gesture, the intended TCP (m), the action it should cause.

    ``new_place`` False means the pose is taken where the hand already is (a gesture change in place).
    """

    gesture: str
    tcp: tuple[float, float, float]
    expect: str | None
    new_place: bool = True


def task_script(cfg: TabletopConfig, fit: ObjectFit, tray: TrayFit, shaker_center=None) -> tuple[KeyPose, ...]:
    """The right-side grasp of seed 000's scenario (Table IV's gestures PR / RG with PH at rest).

    PH at rest → PR beside the shaker (``locate``) → RG in place (``grasp-right``: the gripper moves right by
    ``approach_m``, closes, lifts) → RG over the tray (no action; the window position is where the
    release will happen) → PR in place (``release-right``). ``fit`` is the object's geometry (grasp at
    :meth:`TabletopConfig.grasp_height`, release height from the object's bottom), ``tray`` the tray's
    (release over its footprint centre, above its inner floor); ``shaker_center``
    (3,) m, the bounding-box centre in world, defaults to the marked start position; the operator uses
    where the shaker stands when starting over.
    """
    grasp = cfg.grasp_point(fit, shaker_center)
    pre = grasp - cfg.approach_m * np.asarray(DIRECTIONS["right"])
    release = cfg.tray_release_tcp(fit, tray)
    return (
        KeyPose("PR", tuple(pre), "locate"),
        KeyPose("RG", tuple(pre), "grasp-right", new_place=False),
        KeyPose("RG", tuple(release), None),
        KeyPose("PR", tuple(release), "release-right", new_place=False),
    )


def intended_actions(script: Sequence[KeyPose]) -> tuple[str, ...]:
    return tuple(k.expect for k in script if k.expect is not None)


class LiveRecogniser:
    """Algorithm 1 + Table II run causally over a growing frame stream (labels cached per frame)."""

    def __init__(self, stream: HandStream, config: RecognitionConfig):
        self.stream, self.config = stream, config
        self.labels: list[str] = []
        self.n_windows = 0
        self.n_actions = 0
        self.windows: list[StableWindow] = []

    def _label_new(self) -> None:
        frames = self.stream.frames
        for f in frames[len(self.labels):]:
            self.labels.append(classify(f.hand(self.stream.model.side)))

    def poll(self) -> list[Action]:
        """New actions since the last poll (their ``t`` is stream time, s)."""
        self._label_new()
        frames = self.stream.frames
        if not frames:
            return []
        span = frames[-1].timestamp - frames[0].timestamp
        complete = int((span * self.config.rate_hz + 1e-9) + 1) // self.config.window
        if complete <= self.n_windows:
            return []
        times = [f.timestamp for f in frames]
        pos = [tuple(f.hands[0].palm_position) for f in frames]
        self.windows = stable_windows(resample(times, self.labels, pos, self.config.rate_hz), self.config)
        self.n_windows = len(self.windows)
        acts = generate_actions(self.windows, self.config)
        new = acts[self.n_actions:]
        self.n_actions = len(acts)
        return [replace(a, t=a.t + frames[0].timestamp) for a in new]


def record_window(stream: HandStream, config: RecognitionConfig) -> StableWindow:
    """Demonstration: hold for one Algorithm 1 window after a command; the window it yields."""
    frames = stream.hold(config.window / config.rate_hz + 1.0 / stream.noise.rate_hz)
    side = stream.model.side
    labels = [classify(f.hand(side)) for f in frames]
    times = [f.timestamp for f in frames]
    pos = [tuple(f.hands[0].palm_position) for f in frames]
    return stable_windows(resample(times, labels, pos, config.rate_hz), config)[0]


# ---------------------------------------------------------------------------------------------------
# trials
# ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrialResult:
    """One trial. ``t`` s, ``e`` signed mm (0.0 when nothing was grasped; see ``grasped``), ``s`` 0/1."""

    mode: str
    trial: int
    seed: int
    t: float
    e: float
    s: int
    cause: str | None
    grasped: bool
    actions: tuple[str, ...]
    undesired: tuple[str, ...]
    operator_s: float
    robot_s: float
    records: int  # demonstration: windows recorded; tele/semi: windows recognised
    pairs: tuple[tuple[str, str], ...] = field(repr=False, default=())

    def row(self) -> dict:
        d = asdict(self)
        d.pop("pairs")
        d["actions"] = " ".join(self.actions)
        d["undesired"] = " ".join(self.undesired)
        d["cause"] = self.cause or ""
        return d


@dataclass(frozen=True)
class TrialSpec:
    mode: str
    trial: int
    seed: int
    config: TabletopConfig = DEFAULT_TABLETOP
    noise: OperatorNoise = DEFAULT_NOISE
    timing: MotionTiming = DEFAULT_TIMING
    script: tuple[KeyPose, ...] | None = None  # None = task_script(config, the scene's ObjectFit and TrayFit)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")


class _Trial:
    """Shared state of one trial run."""

    def __init__(self, spec: TrialSpec, sim: Sim):
        self.spec, self.cfg = spec, spec.config
        self.rng = np.random.default_rng(spec.seed)
        self.model = default_hand(self.cfg.side)
        rest_tcp = self.cfg.to_robot(self.cfg.leap_ref)
        self.stream = HandStream(self.model, spec.noise, self.rng, self.cfg.to_hand(rest_tcp), "PH", spec.timing)
        sim.reset()
        self.scene = TabletopScene(sim, self.cfg, home_tcp=rest_tcp, home_pose="PH")
        self.fit, self.tray_fit = self.scene.fit, self.scene.tray_fit
        self.script = spec.script if spec.script is not None else task_script(self.cfg, self.fit, self.tray_fit)
        self.exe = Execution()
        self.sigma = (self.cfg.positioning_sigma_clear_m if spec.mode == "demonstration"
                      else self.cfg.positioning_sigma_occluded_m)
        self.robot_free = 0.0
        self.robot_s = 0.0
        self.executed: list[str] = []
        self.undesired: list[str] = []
        self.start_t = 0.0

    def take(self, key: KeyPose) -> None:
        """Move the hand to a key pose (with the positioning error) and/or change gesture."""
        if key.gesture != self.stream.gesture:  # shape first: a move to a new place corrects the drift
            self.stream.change(key.gesture)
        if key.new_place:
            target = self.cfg.to_hand(key.tcp) + self.rng.normal(0.0, self.sigma, 3) / self.cfg.map_scale
            self.stream.move_to(target)

    def execute(self, action: Action, at: float) -> float:
        """Run an action in physics starting at stream time ``at`` (queued behind the robot)."""
        start = max(at, self.robot_free)
        dur = execute_action(self.scene, action, self.exe)
        self.robot_free = start + dur
        self.robot_s += dur
        self.executed.append(action.name)
        self.exe.log.append({"action": action.name, "start": start, "duration": dur})
        return self.robot_free

    def pairs(self) -> tuple[tuple[str, str], ...]:
        side = self.model.side
        out = []
        for f, tr in zip(self.stream.frames, self.stream.truth):
            if tr is not None:
                out.append((tr, classify(f.hand(side))))
        return tuple(out)

    def finish(self, end_t: float, records: int, recognition_failed: bool) -> TrialResult:
        self.scene._run(self.cfg.end_settle_s)
        ok = self.scene.shaker_on_tray()
        if ok:
            cause = None
        elif recognition_failed or self.undesired:
            cause = "misrecognition"
        else:
            cause = "trajectory"
        e = self.exe.grasp_error_mm if self.exe.grasp_error_mm is not None else 0.0
        return TrialResult(
            mode=self.spec.mode, trial=self.spec.trial, seed=self.spec.seed, t=float(end_t - self.start_t),
            e=float(e), s=int(ok), cause=cause, grasped=bool(self.exe.grasped), actions=tuple(self.executed),
            undesired=tuple(self.undesired), operator_s=float(self.stream.t), robot_s=float(self.robot_s),
            records=records, pairs=self.pairs(),
        )


def _expected_sequence(script) -> list[str]:
    return [k.expect for k in script if k.expect is not None and k.expect != "locate"]


def run_demonstration(tr: _Trial) -> TrialResult:
    cfg, stream = tr.cfg, tr.stream
    rc = RecognitionConfig(rate_hz=cfg.demo_rate_hz)
    want = intended_actions(tr.script)
    records_total = 0
    tr.start_t = stream.t
    actions: list[Action] = []
    ok_array = False
    for _demo in range(cfg.max_demonstrations):
        records: list[StableWindow] = []
        # the rest pose is recorded first: the first action (locate) needs a previous gesture
        keys = (KeyPose("PH", tuple(cfg.to_robot(stream.position)), None, new_place=False),) + tuple(tr.script)
        for key in keys:
            tr.take(key)
            stream.hold(cfg.settle_hand_s)
            for _ in range(cfg.max_records):
                stream.hold(cfg.command_s)
                w = record_window(stream, rc)
                records_total += 1
                if w.gesture == key.gesture:  # the operator sees the right marker in rviz
                    break
            records.append(w)
        actions = generate_actions(records, rc)
        stream.hold(cfg.review_s_per_action * max(1, len(actions)) + cfg.command_s)
        if tuple(a.name for a in actions) == want:
            ok_array = True
            break
        # a wrong array: demonstrate again from the rest pose
        stream.move_to(cfg.to_hand(cfg.to_robot(cfg.leap_ref)))
        stream.change("PH")
    if not ok_array:
        return tr.finish(stream.t, records_total, recognition_failed=True)
    t = stream.t
    for a in actions:
        t = tr.execute(a, t)
    return tr.finish(t, records_total, recognition_failed=False)


def _run_live(tr: _Trial, gated: bool) -> TrialResult:
    """Teleoperation (``gated`` False) and semi-teleoperation (``gated`` True)."""
    cfg, stream = tr.cfg, tr.stream
    rec = LiveRecogniser(stream, RecognitionConfig(rate_hz=cfg.tele_rate_hz))
    expected = _expected_sequence(tr.script)
    done: list[str] = []
    tr.start_t = stream.t
    poll_s = 1.0 / cfg.tele_rate_hz
    failed = False

    current: list[KeyPose | None] = [None]  # the key pose the operator is performing

    def handle(actions: list[Action]) -> None:
        for a in actions:
            if len(done) == len(expected):  # the task ended with the release: later actions are not run
                return
            key = current[0]
            intended = key is not None and key.expect == a.name and a.name == expected[len(done)]
            if a.name == "locate":
                tr.execute(a, a.t)
                continue
            if gated:
                if intended:  # the operator sees the intended action pending and commands it
                    tr.execute(a, a.t + cfg.reaction_s + cfg.command_s)
                    done.append(a.name)
                continue  # a wrong pending action is discarded
            tr.execute(a, a.t)
            if intended:
                done.append(a.name)
            else:
                tr.undesired.append(a.name)

    def advance(frames_fn) -> None:
        frames_fn()
        handle(rec.poll())

    # the rest pose first: one full window of PH so that the first key pose has a previous gesture
    stream.hold(cfg.settle_hand_s + rec.config.window / rec.config.rate_hz)
    handle(rec.poll())
    keys = list(tr.script)
    k = 0
    retries = 0
    recoveries = 0
    seen_undesired = 0
    window_s = rec.config.window / rec.config.rate_hz

    def hold_while(cond) -> None:
        """Hold the pose in polling steps while ``cond()`` and no new undesired action happened."""
        while cond() and len(tr.undesired) == seen_undesired:
            advance(lambda: stream.hold(poll_s))

    while k < len(keys):
        if len(tr.undesired) > seen_undesired:
            # an action the operator did not intend ran: watch it finish, then start over from where the
            # shaker now stands if it still stands upright on the table (seed 000: undesired actions
            # "significantly prolong the execution time and may cause a failure")
            seen_undesired = len(tr.undesired)
            hold_while(lambda: stream.t < tr.robot_free + cfg.reaction_s)
            here = tr.scene.shaker_standing()
            if here is not None and recoveries < cfg.max_recoveries and not tr.scene.shaker_on_tray():
                recoveries += 1
                keys = list(task_script(cfg, tr.fit, tr.tray_fit, here))
                done.clear()
                k, retries = 0, 0
                continue
        key = keys[k]
        current[0] = key
        n_done = len(done)
        advance(lambda key=key: tr.take(key))
        t0 = stream.t
        if key.expect is None or key.expect == "locate":
            # hold long enough for two full windows at this pose (the operator cannot see a stable window)
            hold_while(lambda t0=t0: stream.t < t0 + 2 * window_s)
            if key.expect == "locate":  # ... and until the gripper got there
                hold_while(lambda: stream.t < tr.robot_free + cfg.reaction_s)
            k += 1
            continue
        hold_while(lambda n=n_done, t0=t0: len(done) == n and stream.t < t0 + cfg.max_wait_s)
        if len(done) > n_done:
            hold_while(lambda: stream.t < tr.robot_free + cfg.reaction_s)  # watch the robot finish
            k += 1
            retries = 0
            continue
        if len(tr.undesired) > seen_undesired:
            continue
        if retries >= cfg.max_retries:
            failed = True
            break
        retries += 1
        prev_gesture = keys[k - 1].gesture if k > 0 else "PH"  # not recognised: previous gesture, then this one
        advance(lambda g=prev_gesture: stream.change(g))
        t1 = stream.t
        hold_while(lambda t1=t1: stream.t < t1 + 2 * window_s)
    end = max(tr.robot_free, stream.t if failed else tr.robot_free)
    if not failed and len(done) < len(expected):
        failed = True
    return tr.finish(end, rec.n_windows, recognition_failed=failed)


def run_trial(spec: TrialSpec, sim: Sim | None = None) -> TrialResult:
    """Run one trial headless (a fresh DIRECT Sim unless one is given; it is reset first)."""
    own = sim is None
    sim = sim or Sim(SimConfig())
    try:
        tr = _Trial(spec, sim)
        if spec.mode == "demonstration":
            return run_demonstration(tr)
        return _run_live(tr, gated=spec.mode == "semi-teleoperation")
    finally:
        if own:
            sim.close()


def trial_seed(run_seed: int, mode: str, trial: int) -> int:
    """Per-trial seed derived from the run seed (independent streams per mode and trial)."""
    ss = np.random.SeedSequence([int(run_seed), MODES.index(mode), int(trial)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def run_trials(modes: Sequence[str] = MODES, trials: int = 20, seed: int = 0,
               config: TabletopConfig = DEFAULT_TABLETOP, noise: OperatorNoise = DEFAULT_NOISE,
               timing: MotionTiming = DEFAULT_TIMING,
               progress: Callable[[int, int], None] | None = None) -> list[TrialResult]:
    """All trials of the given modes, in order (one reused DIRECT Sim)."""
    for m in modes:
        if m not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {m!r}")
    if not (isinstance(trials, int) and trials >= 1):
        raise ValueError(f"trials must be a positive integer, got {trials!r}")
    out = []
    total = len(modes) * trials
    with Sim(SimConfig()) as sim:
        for m in modes:
            for i in range(trials):
                spec = TrialSpec(m, i, trial_seed(seed, m, i), config, noise, timing)
                out.append(run_trial(spec, sim))
                if progress:
                    progress(len(out), total)
    return out


def summarise(results: Sequence[TrialResult]) -> dict[str, dict]:
    """Per mode: n, mean t, mean e, mean |e|, success rate, causes (counts)."""
    out: dict[str, dict] = {}
    for m in dict.fromkeys(r.mode for r in results):
        rs = [r for r in results if r.mode == m]
        causes = {c: sum(r.cause == c for r in rs) for c in CAUSES}
        out[m] = {
            "n": len(rs), "t_mean": float(np.mean([r.t for r in rs])),
            "e_mean": float(np.mean([r.e for r in rs])), "e_abs_mean": float(np.mean([abs(r.e) for r in rs])),
            "success_rate": float(np.mean([r.s for r in rs])), "causes": causes,
            "undesired_actions": int(sum(len(r.undesired) for r in rs)),
        }
    return out
