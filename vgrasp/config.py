"""The grasp configuration: rule thresholds, disturbance model, gesture FSM and snapback settings.

:class:`GraspConfig` is a frozen :class:`~vgrasp.configio.Config` (fields declared with their ranges);
:func:`load_config` reads it from TOML. The file is flat (keys = field names) with optional per-material tables::

    angle_deg = 90.0
    pairing = "opposition"
    friction = 0.5

    [materials.rubber]
    angle_deg = 80.0
    friction = 0.9

    [materials.steel]
    angle_mode = "friction"           # θ = θ_crit(μ) = 180° − 2·atan(μ) for this material

Every default says where it comes from.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .configio import Config, choice, flag, integer, number, tables

PAIRINGS: tuple[str, ...] = ("all-pairs", "opposition")
#: Rule 2 threshold modes: ``"fixed"`` uses ``angle_deg``; ``"friction"`` derives θ from the pair's μ
#: (:func:`friction_angle_deg`), ignoring ``angle_deg``; ``"coulomb"`` uses ``angle_deg`` for the
#: pairing *and* asks the widest pair (the grasp's main opposition) to exceed θ_crit(μ): Coulomb's
#: wedge condition on the pinch that squeezes, the other fingers judged by the fixed θ.
ANGLE_MODES: tuple[str, ...] = ("fixed", "friction", "coulomb")
#: What the gesture thresholds are multiples of: ``"m"`` the thumb metacarpal (seed 001 eq 3), ``"index"``
#: the calibrated index finger length (proximal + middle + distal bone; docs/rules.md, "Choosing α and β").
GESTURE_SCALES: tuple[str, ...] = ("m", "index")
#: The pinch value: ``"mean"`` seed 001 eq 2 (mean distance of the four tips to the thumb tip),
#: ``"nearest"`` the distance to the nearest tip (the device's own pinch, docs/rules.md).
PINCH_VALUES: tuple[str, ...] = ("mean", "nearest")
#: The grab value: ``"eq1"`` seed 001 eq 1 (mean fingertip-to-palm distance, thresholds α·s, β·s), ``"flexion"``
#: the least-flexed finger's flexion (each finger's larger of its middle-joint flexion and its knuckle flexion
#: less ``flexion_knuckle_offset_deg``; thresholds ``flexion_enter_deg`` / ``flexion_leave_deg``; docs/rules.md,
#: "A flexion grab value").
GRAB_VALUES: tuple[str, ...] = ("eq1", "flexion")
_MATERIAL_KEYS = ("angle_deg", "friction", "angle_mode")
#: Rule 2's threshold θ lies strictly between 0° and 180° (a pair "passes" when its normal angle is > θ,
#: so θ = 180° could never pass and θ = 0° would pass every pair that is not exactly parallel).
ANGLE_RANGE_DEG: tuple[float, float] = (0.0, 180.0)


def angle_deg(default=None, *, optional: bool = False):
    """A Rule 2 threshold field θ in degrees, in the open interval ``ANGLE_RANGE_DEG``."""
    lo, hi = ANGLE_RANGE_DEG
    return number(default, gt=lo, lt=hi, unit="degrees", optional=optional)


def friction_angle_deg(mu):
    """The Coulomb normal-angle threshold θ_crit = 180° − 2·atan(μ), degrees (scalar or array).

    Two pads whose outward normals are ψ apart each lean (180° − ψ)/2 from the line joining them; a
    squeeze along that line stays inside both friction cones (half-angle atan μ) iff ψ > θ_crit
    (docs/rules.md, "Rule 2 from the friction cone"). μ = 1 gives the seed's 90°; μ = 0 gives 180°
    (nothing passes); μ → ∞ gives 0°.
    """
    a = 180.0 - 2.0 * np.degrees(np.arctan(np.asarray(mu, dtype=float)))
    return float(a) if a.ndim == 0 else a


#: Largest friction coefficient anywhere (a material's, the rules' μ, a physics μ): above 5 no real
#: material pair is that sticky, and at μ 1e9 the wrench LP breaks down (fewer grasps force-closure
#: than at 1e4, which cannot be).
MAX_FRICTION = 5.0
#: Largest object mass (kg) and disturbance (N) the rules take: a hand holds kilograms; at 1e300 kg
#: the friction sums overflow to NaN and infinity.
MAX_MASS_KG = 1000.0
MAX_DISTURBANCE_N = 1e5
#: Largest normal force per finger (N) the rules take: a human power grip totals a few hundred newtons.
MAX_FINGER_FORCE_N = 1000.0
#: The radius of a fingertip pad's contact patch with an object, m: a judgement call of the order of
#: the human fingertip's patch at a few newtons (a patch ~1 cm across; the hand's distal pads are
#: spheres of the fingers' 8–10 mm radii), not a value measured in this project (docs/physics_truth.md,
#: "Soft-finger pads"; docs/references.md). The ground truth's soft pads and the torque rule share it.
PAD_CONTACT_RADIUS_M = 0.005
#: The ground truth's pads (``TruthProtocol.pad_torsion``, ``vgrasp grasps --pad-torsion``): soft fingers or
#: point contacts (docs/physics_truth.md, "Soft-finger pads").
PAD_TORSIONS: tuple[str, ...] = ("soft", "point")
#: How far (m) the torque rule may let the centre of mass swing about the pinch axis before judging
#: the torque (``GraspConfig.torque_swing_m``, off by default): the ground truth's success criterion,
#: the centre of mass within 1 cm of its place in the hand (the issue's; ``TruthProtocol.tolerance_m``).
TORQUE_SWING_M = 0.01
#: The largest soft-finger torsion γ (m) a config may give the wrench LP (``wrench_torsion_m``): 15×
#: the truth's pad at μ 1 ((2/3)·a = 3.3 mm), beyond any fingertip patch. ``vgrasp friction-check``
#: refuses a torsion case whose γ would lie beyond it (its rules are judged at that γ).
MAX_WRENCH_TORSION_M = 0.05
#: Uniform pressure p = N / (π a²) over a circular patch: the largest moment about the normal a
#: contact resists is ∫ μ·p·r dA = (2/3)·μ·N·a (the soft-finger limit, docs/references.md).
SOFT_FINGER_FACTOR = 2.0 / 3.0


@dataclass(frozen=True)
class MaterialOverride(Config):
    """Per-material replacements of the rule thresholds (``None`` = keep the base value).

    The one override type: a grasp config's ``[materials.NAME]`` tables and an object spec's
    ``[material.rules]`` table are both read into it.

    angle_deg : Rule 2 threshold θ in degrees, in (0, 180).
    friction : Coulomb friction coefficient μ ≥ 0 of finger on this material.
    angle_mode : ``"fixed"`` (θ = angle_deg), ``"friction"`` (θ = θ_crit(μ)) or ``"coulomb"`` (θ =
        angle_deg and the widest pair beyond θ_crit(μ)) for this material.
    """

    what = "material override"

    angle_deg: float | None = angle_deg(optional=True)
    friction: float | None = number(None, ge=0, le=MAX_FRICTION, optional=True)
    angle_mode: str | None = choice(None, ANGLE_MODES, optional=True)

    def values(self) -> dict[str, Any]:
        """The overrides that are set, as ``{"angle_deg": θ, "friction": μ, "angle_mode": m}`` (keys optional)."""
        return {k: getattr(self, k) for k in _MATERIAL_KEYS if getattr(self, k) is not None}


@dataclass(frozen=True)
class GraspConfig(Config):
    """Grasp-rule engine settings (SI units).

    Rules (docs/rules.md)
    ---------------
    angle_deg : Rule 2 threshold θ, degrees; a pair passes when its normal angle is strictly > θ.
    angle_mode : ``"fixed"`` — θ is ``angle_deg``; ``"friction"`` — θ is θ_crit = 180° − 2·atan(μ)
        of the pair's μ (:func:`friction_angle_deg`; the object's μ, else the material's, else
        ``friction``), the threshold two opposed pads need to hold by Coulomb friction;
        ``"coulomb"`` — θ is ``angle_deg`` and the widest pair must also exceed θ_crit(μ).
    pairing : ``"all-pairs"`` (every pair of counted fingers) or ``"opposition"`` (every finger has
        at least one partner beyond θ).
    friction : default finger–object friction coefficient μ (an object's own μ overrides it).
    finger_force : N, the normal force each finger applies when no physics force is known.
    collinear_area : m², Rule 1: three contacts count as "not on one line" when some triangle of
        them has an area strictly above this.
    wrench : also run the stricter wrench-space LP check (forces *and* torques) after the
        friction-cone rule; the grasp then needs both.
    wrench_cone_edges : edges of the linearised (inscribed) friction pyramid in the LP.
    wrench_torsion_m : γ, m: soft-finger contacts in the LP — each contact may also resist a moment
        about its normal of up to γ × its normal force (0 = point contacts).
    torque : the scalar torque rule (no LP): the disturbance's torque about the widest opposed
        pair's contact axis must not exceed what the contacts resist about it — each contact's
        soft-finger torsion (2/3)·μ·f·a about its normal, plus each finger's friction cone at its
        lever arm (docs/rules.md, "The torque rule").
    torque_pad_radius_m : a, m: the pads' contact-patch radius in the torque rule's (2/3)·μ·a.
    torque_swing_m : m, how far the torque rule lets the centre of mass swing about the pinch axis
        before it judges the torque (0 = at the pose; :data:`TORQUE_SWING_M`, the truth's 1 cm).

    Disturbance model
    -----------------
    gravity : include m·g (along −z) in the disturbance F_e.
    hand_acceleration : include the inertial force −m·a of the hand's acceleration when known.

    Holding and gestures (seed 001 §3)
    ----------------------------------
    hold_grace_s : s, how long the rules may fail (tracking loss included) before a held object is released.
    alpha, beta : grab-gesture threshold constants, G_T = α·s, R_T = β·s (β ≥ α), s = the hand's scale length
        (``gesture_scale``: the seed's thumb metacarpal length m, or the index finger length).
    pinch_alpha, pinch_beta : the same for the pinch gesture (the seed uses one pair for both; eq 2's
        scale differs between a fist and a pinch, so they are separate here, docs/rules.md).
    gesture_scale : what the thresholds are multiples of: ``"m"`` (the thumb metacarpal, seed 001 eq 3) or
        ``"index"`` (the calibrated index finger length), see :data:`GESTURE_SCALES`.
    pinch_value : ``"mean"`` (seed 001 eq 2) or ``"nearest"`` (the thumb tip to the nearest other tip).
    grab_value : ``"eq1"`` (seed 001 eq 1, thresholds α·s, β·s) or ``"flexion"`` (the least-flexed of the four
        fingers, a finger's flexion the larger of its pip flexion and its mcp flexion less
        ``flexion_knuckle_offset_deg``), see :data:`GRAB_VALUES`.
    flexion_enter_deg, flexion_leave_deg : with ``grab_value = "flexion"``: the grab latch turns on when the
        least-flexed finger is flexed more than ``flexion_enter_deg`` and off when it is flexed
        ``flexion_leave_deg`` or less (leave ≤ enter); α, β then only serve eq 1's value in the history.
    flexion_knuckle_offset_deg : δ, the knuckle flexion a finger needs beyond its pip flexion to count.
    slope_threshold : S_T in m/s; snapback stops walking back at a state whose slope |dGV/dt| < S_T.
    history_n : N, hand states kept for snapback.
    v_cutoff : m, seed 001 eqs 5–6: a frame whose palm is this far from the mean of the last five
        palm positions is dropped.
    materials : per-material overrides of θ and μ (see :meth:`for_material`).
    """

    # θ = 80°: the pad-truth study's choice (docs/tuning.md, "The default setting"): with the opposition
    # pairing in the coulomb mode, F1 0.71 against 0.56 at 90° — a finger resting on a face
    # perpendicular to the pinch is exactly 90° from it, which the strict "> 90°" refuses. Seed 001
    # §4.1's "temporarily defined as 90°" is the seed001 preset (docs/rules.md).
    angle_deg: float = angle_deg(80.0)
    # "coulomb": the pad-truth study's choice (docs/tuning.md, "The default setting"): the fixed θ
    # for the pairing, and the widest pair within Coulomb's wedge condition, so a squeeze that pushes
    # the object out of a pinch is refused (vgrasp friction-check's wedge); the seed's literal rule is
    # "fixed" (the seed001 preset).
    angle_mode: str = choice("coulomb", ANGLE_MODES)
    # opposition: the pad-truth study's choice (docs/tuning.md); the seed's literal all-pairs is the
    # seed001 preset.
    pairing: str = choice("opposition", PAIRINGS)
    # μ = 0.5: judgement call, mid-range of dry finger-pad friction on plastics/wood (~0.3–0.8); tune per
    # material with the threshold sweep. docs/pybullet.md's squeeze test used 0.3.
    friction: float = number(0.5, ge=0, le=MAX_FRICTION)
    # 5 N per finger: docs/rules.md (geometry-only evaluation).
    finger_force: float = number(5.0, gt=0, le=MAX_FINGER_FORCE_N, unit="N")
    # 1e-5 m² (= a 10 mm × 2 mm triangle): docs/rules.md.
    collinear_area: float = number(1e-5, ge=0, unit="m²")
    # The LP check is optional (docs/rules.md, "an optional mode"): off by default.
    wrench: bool = flag(False)
    # 8 edges: a common choice for a linearised friction cone (inscribed pyramid loses ≤ 1 − cos(π/8) ≈ 7.6%).
    wrench_cone_edges: int = integer(8, ge=3, le=64)
    # 0 m: point contacts, the friction-cone rule's own model. A fingertip pad's torsional friction is
    # (2/3)·μ·a (SOFT_FINGER_FACTOR, PAD_CONTACT_RADIUS_M: 1.7 mm at μ 0.5); the point-pad study's
    # choice, 5 mm, is the pad-truth preset (docs/tuning.md, "Rule families against the pad truth").
    wrench_torsion_m: float = number(0.0, ge=0, le=MAX_WRENCH_TORSION_M, unit="m")
    # Off by default until the pad study decides (docs/tuning.md, "The torque rule").
    torque: bool = flag(False)
    # PAD_CONTACT_RADIUS_M: the ground truth's soft-finger pad, so the rule and the truth share one
    # torsion model.
    torque_pad_radius_m: float = number(PAD_CONTACT_RADIUS_M, gt=0, le=0.1, unit="m")
    # 0 m: the torque at the grasp's own pose. TORQUE_SWING_M (the ground truth's 1 cm tolerance) lets
    # the object swing about the pinch axis as far as its centre of mass may move and judges the
    # torque there (docs/rules.md, "The torque rule"; docs/tuning.md, "Where the default is wrong").
    torque_swing_m: float = number(0.0, ge=0, le=0.1, unit="m")
    # docs/rules.md: F_e defaults to gravity on the object plus m·a of the hand when known.
    gravity: bool = flag(True)
    hand_acceleration: bool = flag(True)
    # 0.25 s: judgement call, about 28 frames at 110 fps; bridges the short tracking gaps of the shared
    # recordings while a deliberate open-hand release still ends within a quarter second.
    hold_grace_s: float = number(0.25, ge=0, unit="s")
    # α, β (grab) and α_p, β_p (pinch): chosen on the six shared recordings by
    # experiments/rules/choose_alpha_beta.py (docs/rules.md, "Choosing α and β"): per gesture the grid
    # point with the best worst-recording agreement with the device's own flags (grab 0.82–1.0, pinch
    # 0.89–1.0). The seed shares one pair between the gestures; a shared pair reaches only 0.81.
    alpha: float = number(1.56, gt=0)
    beta: float = number(2.36, gt=0)
    pinch_alpha: float = number(1.78, gt=0)
    pinch_beta: float = number(1.90, gt=0)
    # S_T = 0.02 m/s: measured on the shared recordings (docs/rules.md): still hands stay below ~0.01 m/s
    # of |dGV/dt|, opening a grab or pinch runs at ~0.05–0.3 m/s.
    slope_threshold: float = number(0.02, ge=0, unit="m/s")
    # N = 60: judgement call, ~0.5 s at 115 fps, longer than a release (the seed gives no N).
    history_n: int = integer(60, ge=1)
    # 0.05 m: judgement call (eqs 5–6 give no value): at 110 fps a palm moving 2 m/s sits ~3.6 cm from the
    # mean of its last five positions; the largest V_i on the shared recordings is 17 mm (grab.json).
    v_cutoff: float = number(0.05, gt=0, unit="m")
    materials: Mapping[str, MaterialOverride] = tables(MaterialOverride)
    # m and eq 2: the seed's (eq 3, eq 2). The index finger with the nearest tip follows the device's pinch flag
    # in every leave-one-recording-out fold (worst 0.985 against eq 2's 0.599) but the nearest tip stays apart
    # in a power grasp around an object, which eq 2's latch lets the engine attach (docs/rules.md, "Choosing
    # α and β"); that choice is experiments/rules/gesture_device_agreement.toml.
    gesture_scale: str = choice("m", GESTURE_SCALES)
    pinch_value: str = choice("mean", PINCH_VALUES)
    # eq 1: the seed's. "flexion" follows the device's grab flag in every leave-one-take-out fold of the 15 takes of
    # the public LeapJS recordings (worst 0.970 against eq 1's 0.820) but was found by looking at those takes
    # (docs/rules.md, "A flexion grab value"); that choice is experiments/rules/gesture_device_agreement.toml.
    grab_value: str = choice("eq1", GRAB_VALUES)
    # δ = 10°, enter 52°, leave 42°: chosen on the six shared recordings by experiments/rules/choose_alpha_beta.py
    # --grab flexion (best worst-recording agreement, 0.992; docs/rules.md); over the 15 takes the choice is
    # 12°, 50°, 40°. Used only with grab_value = "flexion".
    flexion_enter_deg: float = number(52.0, gt=0, lt=180, unit="degrees")
    flexion_leave_deg: float = number(42.0, gt=0, lt=180, unit="degrees")
    flexion_knuckle_offset_deg: float = number(10.0, ge=0, lt=180, unit="degrees")

    what = "grasp config"

    def __post_init__(self):
        if self.beta < self.alpha:
            raise ValueError(f"beta must be >= alpha (seed 001 eq 4), got alpha={self.alpha}, beta={self.beta}")
        if self.pinch_beta < self.pinch_alpha:
            raise ValueError(
                f"pinch_beta must be >= pinch_alpha (seed 001 eq 4), got pinch_alpha={self.pinch_alpha}, "
                f"pinch_beta={self.pinch_beta}"
            )
        if self.flexion_leave_deg > self.flexion_enter_deg:
            raise ValueError(
                f"flexion_leave_deg must be <= flexion_enter_deg (the latch leaves at less flexion than it enters), "
                f"got flexion_enter_deg={self.flexion_enter_deg}, flexion_leave_deg={self.flexion_leave_deg}"
            )

    # -- lookups ---------------------------------------------------------------------------------
    def material_values(self, material: str | None) -> tuple[float, float]:
        """``(angle_deg, friction)`` for a material (base values where it has no override)."""
        ov = self.materials.get(material) if material is not None else None
        if ov is None:
            return self.angle_deg, self.friction
        return (
            self.angle_deg if ov.angle_deg is None else ov.angle_deg,
            self.friction if ov.friction is None else ov.friction,
        )

    def material_angle_mode(self, material: str | None) -> str:
        """The Rule 2 threshold mode for a material (the base ``angle_mode`` where it has no override)."""
        ov = self.materials.get(material) if material is not None else None
        return self.angle_mode if ov is None or ov.angle_mode is None else ov.angle_mode

    def rule2_angle_deg(self, material: str | None, mu: float | None = None) -> float:
        """The θ Rule 2's pairing compares with for a material: its fixed θ, or θ_crit(μ) in
        ``"friction"`` mode (μ = ``mu`` when given, e.g. the object's own, else the material's)."""
        angle, mat_mu = self.material_values(material)
        if self.material_angle_mode(material) == "friction":
            return friction_angle_deg(mat_mu if mu is None else mu)
        return angle

    def for_material(self, name: str | None) -> "GraspConfig":
        """This config with θ, μ and the θ mode replaced by the material's overrides (unchanged for an
        unknown name)."""
        angle, mu = self.material_values(name)
        mode = self.material_angle_mode(name)
        if angle == self.angle_deg and mu == self.friction and mode == self.angle_mode:
            return self
        return replace(self, angle_deg=angle, friction=mu, angle_mode=mode)

    def with_materials(self, materials: Mapping[str, MaterialOverride | Mapping]) -> "GraspConfig":
        """Add / replace material overrides (e.g. the ones read from object specs in ``objects/``)."""
        return replace(self, materials={**self.materials, **dict(materials)})

    def override(self, **values) -> "GraspConfig":
        """Replace base values; a replaced ``angle_deg`` / ``friction`` / ``angle_mode`` also wins over
        material overrides.

        This is what command-line flags do: ``--angle 100`` means θ = 100° for every material.
        ``None`` values are ignored.
        """
        values = {k: v for k, v in values.items() if v is not None}
        if not values:
            return self
        mats = dict(self.materials)
        for key in _MATERIAL_KEYS:
            if key in values:
                mats = {n: replace(o, **{key: None}) for n, o in mats.items()}
        return replace(self, **values, materials=mats)

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "materials"}
        out["materials"] = {n: o.values() for n, o in self.materials.items()}
        return out


def config_from_dict(data: Mapping[str, Any]) -> GraspConfig:
    """Build a :class:`GraspConfig` from a mapping (as read from TOML); unknown keys are refused."""
    return GraspConfig.from_dict(data)


#: Named configurations (``--config NAME`` wherever a GraspConfig file is taken; :func:`preset`): the
#: field values that differ from :class:`GraspConfig`'s defaults.
PRESETS: dict[str, Mapping[str, Any]] = {
    # Seed 001 §4.1's literal Rule 2: *every* pair of contact normals strictly more than 90° apart, a
    # fixed θ (docs/rules.md). The engine's default until the pad-truth study chose the opposition
    # pairing (docs/tuning.md, "The default setting").
    "seed001": {"pairing": "all-pairs", "angle_deg": 90.0, "angle_mode": "fixed"},
    # The family that agrees best with the pad ground truth (docs/tuning.md, "Rule families against
    # the pad truth"): the wrench LP with soft fingers decides (force *and* torque,
    # bounded by finger_force; γ 5 mm: the best of 2, 5 and 10 mm on both candidate sets of the
    # study); Rule 2 refuses pairs under 60° and a widest pair outside Coulomb's
    # wedge condition (the LP alone would accept a squeeze that pushes the object out, having no
    # disturbance to resist). An LP per judgement (~1–2 ms):
    # for offline evaluation (`vgrasp grasps`, `rules check`), not the frame loop.
    "pad-truth": {"pairing": "opposition", "angle_deg": 60.0, "angle_mode": "coulomb", "wrench": True,
                  "wrench_torsion_m": 0.005},
    # The default plus the torque rule with the truth's pad (a 5 mm) and its 1 cm tolerance as the
    # swing (docs/tuning.md, "Where the default is wrong": F1 0.850 / 0.710 / 0.861 / 0.861 against
    # the default's 0.829 / 0.706 / 0.828 / 0.859 on the soft pad study); no LP, usable per frame.
    "pad-torque": {"torque": True, "torque_swing_m": TORQUE_SWING_M},
}


def preset(name: str) -> GraspConfig:
    """The named configuration :data:`PRESETS` ``[name]`` (the defaults with its values)."""
    if name not in PRESETS:
        raise ValueError(f"unknown GraspConfig preset {name!r:.40} (presets: {', '.join(sorted(PRESETS))})")
    return GraspConfig.from_dict(PRESETS[name])


def load_config(path: str | Path) -> GraspConfig:
    """Read a :class:`GraspConfig` from a TOML file, or a preset's name (:data:`PRESETS`).

    A name of :data:`PRESETS` is the preset unless a file of that name exists (a path wins).
    Raises ``ValueError`` naming the file for unreadable TOML, unknown keys or invalid values.
    """
    if isinstance(path, str) and path in PRESETS and not Path(path).exists():
        return preset(path)
    return GraspConfig.from_toml(path)
