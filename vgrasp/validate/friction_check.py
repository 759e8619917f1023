"""The project's own hand on the two canonical Coulomb tests, and the rules judged on them.

* ``load`` — the thumb and index pads squeeze a box, cylinder or sphere (the shipped primitive's
  shape and width: PyBullet's exact box and sphere, and for the cylinder a 64-facet convex hull with
  a facet centred under each pad, because PyBullet's implicit cylinder gets its contact normals up to
  ~0.9° wrong at hand scale, :data:`CYLINDER_FACETS`) with the commanded force; the support is
  removed and gravity is the load: Coulomb says it holds iff μ ≥ μ_theory = m·g / ΣN, with ΣN
  the pads' *measured* normal forces.
* ``wedge`` — the same pads squeeze a prism whose two faces lean by α (built in code), gravity
  off: the squeeze itself pushes it out unless μ ≥ μ_theory = tan α. The pinch is solved at the
  width where the pad spheres touch the leaning faces (:func:`wedge_pinch_width`), so the pads
  press mid-travel, not jammed at their joint limits.
* ``torsion`` (only when asked) — the load test's primitive with its centre of mass moved by d
  (``offset_m``) off the pinch line, horizontally: the weight's torque m·g·d about the pinch line
  can only be resisted by the pads' torsional (spinning) friction, each contact resisting a moment
  about its normal of up to γ × its normal force (the soft-finger model, docs/rules.md): it holds
  iff γ ≥ γ_theory = m·g·d / ΣN. The lateral μ is set high enough that sliding is not the limit
  (:data:`TORSION_SLIDE_FACTOR`); the bisection is on the object's ``spinningFriction`` (pads 0,
  hand μ 1: PyBullet's pair coefficient is γ_A·μ_B + γ_B·μ_A, docs/pybullet.md, so the pair's γ is
  the object's).

The physical critical μ (γ for torsion) is found by bisection on the object's friction (hand μ 1; PyBullet
multiplies the two, docs/pybullet.md) to ±1 % (:data:`MU_REL_TOL`). The rule engine then judges
the measured contacts (points, normals, forces) at 0.9·μ_physical and 1.1·μ_physical with a given
configuration (the default one): it must reject below and accept above. MotrixSim's "critical
friction slip test" checks an engine the same way (docs/references.md); here it checks the hand and
the rules.

The hand is the ground-truth pad hand (:mod:`vgrasp.sim.squeeze`) in a pinch solved by
:func:`solve_pinch`: the thumb and index pads aimed at each other along one line (their pad axes are
set along that line, a few degrees off the palmar direction). It is a two-pad rig: the hand is
rigid at the pinch (fixed finger joints, ``HandBody(frozen=True)``), both pads press with the
commanded force, and every other link is collision-free against the test object, so the pads
alone hold it. With position-motor fingers instead, the thumb chatters under the squeeze and walks
the object out of the pinch at any μ (docs/physics_truth.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pybullet
from scipy.optimize import least_squares

from ..config import MAX_WRENCH_TORSION_M, SOFT_FINGER_FACTOR, GraspConfig
from ..configio import Config, integer, number
from ..errors import InputError
from ..contacts import contacts_from_pybullet
from ..hand.model import HandModel
from ..hand.pads import PadConfig, distal_frames, pad_centres
from ..objects.library import resolve_object
from ..objects.spec import ObjectSpec
from ..rules import ObjectProps, evaluate
from ..sim.hand_body import HandBody, HandBodyConfig
from ..sim.squeeze import MAX_SQUEEZE_N, PadSqueeze
from ..sim.world import Sim, SimConfig
from ..units import GRAVITY, quat_angle_deg

#: The squeeze's pad forces are averaged over its last FORCE_AVERAGE_S (one step's reading carries
#: solver noise), s.
FORCE_AVERAGE_S = 0.02
#: The first bracket around the guess (theory), widened by 1.6× steps while it does not straddle the
#: boundary: the bisection checks both sides, the guess only saves runs.
BRACKET = (0.9, 1.12)
#: Below this μ the bisection stops widening (a case that holds at no friction has no boundary).
MU_MIN = 1e-4
#: The longest hold a case is given (s): a 0.4 kg wedge under 1 N pads at 10° needs ~0.96 s.
MAX_HOLD_S = 1.5
#: Relative tolerance of the bisected critical μ (the issue's ±1 %).
MU_REL_TOL = 0.01
#: The shipped primitives the load test knows, and the default test cases.
LOAD_OBJECTS = ("box", "cylinder", "sphere")
DEFAULT_ALPHAS_DEG = (10.0, 25.0, 40.0)
DEFAULT_MASSES_KG = (0.05, 0.2, 0.4)
#: Wedge face angles a case may take, degrees in (0, ALPHA_MAX_DEG]: the pads' normals are 180° − 2α
#: apart, so at 50° they are 80° apart and the default rules' opposition threshold (more than 80°)
#: can accept no μ; measured to 45° (ratios within 0.0072), at 55° the ratio is 0.94.
ALPHA_MAX_DEG = 45.0
#: Heaviest object a case may take (kg). A load case also needs m·g / 2N within the bisection's
#: ``mu_max`` (8): a heavier one for its squeeze is refused as not holding (1 N on 5 kg needs μ 24.5).
#: The issue's range is 0.05–0.4 kg.
MASS_MAX_KG = 5.0
DEFAULT_WEDGE_MASS_KG = 0.1
#: Verdicts are asked at these multiples of μ_physical (the issue's 0.9 / 1.1).
BELOW, ABOVE = 0.9, 1.1
#: The verdicts the rules must give (reject below, accept above), and the Rule 2 modes also judged.
RIGHT = {"below": False, "above": True}
ANGLE_MODES = ("fixed", "friction", "coulomb")
#: The torsion test: default centre-of-mass offset (m) and mass (kg) when only ``tests`` asks for it.
DEFAULT_OFFSETS_M = (0.01,)
DEFAULT_TORSION_MASS_KG = 0.1
#: Torsion: the object's lateral μ is this many times what sliding needs (m·g / 2N per pad, with the
#: commanded N), at least 1, so the pads' lateral friction never limits the hold.
TORSION_SLIDE_FACTOR = 4.0
#: Torsion: a hold also fails once the object has turned this far (deg) about any axis. A case that
#: holds turns by ~0.001° (measured); with γ 1 % short of the boundary 1° is reached within 0.3 s.
TORSION_SLIP_DEG = 1.0
#: Torsion: how far the bisected γ may lie above m·g·d / 2N of the *commanded* N (γ / theory
#: 0.993–1.000, docs/physics_truth.md; the pads' measured forces within 2 % of the command,
#: tests/test_friction_check.py): 5 %, rounded up.
TORSION_BOUND_SLACK = 1.05
#: The largest centre-of-mass offset a torsion case may take (m): beyond it the offset leaves the
#: smallest primitive's pinch far behind.
MAX_OFFSET_M = 0.05
#: The tests a Case may name; ``default_cases`` makes the first two unless asked for torsion.
TESTS = ("load", "wedge", "torsion")
DEFAULT_TESTS = ("load", "wedge")
#: Where the object centre sits in the world (no ground: a dropped object just falls).
CENTRE = (0.0, 0.0, 1.0)
#: The wedge prism: width across the pads at the pad line, depth (along y) and height (along z), m.
WEDGE_WIDTH_M = 0.04
WEDGE_DEPTH_M = 0.03
WEDGE_HEIGHT_M = 0.03
#: The load and torsion tests' cylinder is a convex hull, a prism of this many side facets with one
#: facet centred on each pad (±x), not PyBullet's implicit GEOM_CYLINDER: on the implicit cylinder
#: Bullet's GJK stops at an absolute tolerance and its sphere–cylinder normals come out 0.3–0.9° off
#: radial at hand scale (0.38° for the 10.5 mm pad on the 33 mm cylinder, 5.6° at a tenth of that
#: size, 0.05° at ten times; the same at any solver setting; docs/pybullet.md): at 10 N on a 0.05 kg
#: cylinder a 0.18 N sideways push against a 0.49 N weight (critical μ 1.089 × Coulomb's). A sphere
#: pad on a facet centre gets the facet's normal, which there is the cylinder's radial normal, to
#: 0.001° (measured from 32 facets up). 64: the polygon lies within R·(1/cos(π/64) − 1) = 0.04 mm of
#: the round side, and a facet spans ±1.6 mm about its pad.
CYLINDER_FACETS = 64
#: The collision margin of the check's convex hulls (the cylinder and the wedge), m. PyBullet pads a
#: hull outward by its default margin (1 mm: a sphere 3 mm off a facet reads 2 mm), which widens the
#: object by 2 mm and rounds its edges; 0 keeps a hull its vertices (the pad sphere carries its own
#: margin, its radius).
HULL_MARGIN_M = 0.0
#: The pinch fit: random starts (seeded: same pinch every run) and the weight that makes the pad
#: distance a constraint next to the unit-vector facing terms (1 mm off costs like 1 rad).
#: Keep the pinch this far inside the joint limits: a finger held at a limit chatters between its
#: motor and the limit under the squeeze (measured: the object then creeps up out of the pinch).
PINCH_LIMIT_MARGIN_RAD = 0.05
PINCH_STARTS = 12
PINCH_SEED = 0
PINCH_DISTANCE_WEIGHT = 1000.0
#: A start whose cost is below PINCH_GOOD_COST (both pads within ~PINCH_GOOD_DEG of facing each other)
#: is kept at once: the pad axes are aimed along the pinch line afterwards anyway.
PINCH_GOOD_DEG = 20.0
PINCH_GOOD_COST = 0.5 * 2 * (2 * math.sin(math.radians(PINCH_GOOD_DEG) / 2)) ** 2


class NoBoundary(InputError, ValueError):
    """A case that holds at no μ up to ``mu_max`` (too heavy for the squeeze), or a torsion case whose
    γ the rules cannot be judged at (:data:`~vgrasp.config.MAX_WRENCH_TORSION_M`): bad input to the check."""


@dataclass(frozen=True)
class FrictionCheckConfig(Config):
    """Timing and detection of one friction-check run (SI units).

    ramp_s, squeeze_s
        The squeeze rises over ``ramp_s`` and is held until ``squeeze_s`` with the object supported.
    hold_s, slip_m
        After the support is removed the object must stay within ``slip_m`` of its position
        relative to the two pads for ``hold_s``. At 1 % below the critical μ the object
        accelerates at ~0.01·g (load) and leaves 2 mm within 0.2 s, so 0.3 s resolves ±1 %
        (measured: the ratios are those of 0.5 s, docs/physics_truth.md).
    mu_max
        Bisection bound on the object's μ; a case that needs more is reported as not holding.
    solver_iterations, timestep_s
        Physics settings (the ground truth's).
    finger_torque_nm, palm_max_force_n
        The stiff finger hold and the fixed palm (the ground truth's, :class:`TruthProtocol`).
    """

    what = "friction check"

    ramp_s: float = number(0.1, gt=0, unit="s")
    squeeze_s: float = number(0.2, gt=0, unit="s")
    hold_s: float = number(0.3, gt=0, unit="s")
    slip_m: float = number(0.002, gt=0, unit="m")
    mu_max: float = number(8.0, gt=0)
    solver_iterations: int = integer(50, ge=1, le=1000)
    timestep_s: float = number(1.0 / 240.0, gt=0, le=0.05, unit="s")
    finger_torque_nm: float = number(5.0, gt=0, unit="N·m")
    palm_max_force_n: float = number(500.0, gt=0, unit="N")

    def steps(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.timestep_s)))


@dataclass(frozen=True)
class Case:
    """One friction-check case: ``test`` "load" (``object`` a shipped primitive), "wedge"
    (``alpha_deg``) or "torsion" (a shipped primitive whose centre of mass is ``offset_m`` off the
    pinch line), object mass kg and commanded squeeze N per pad."""

    test: str
    object: str
    alpha_deg: float | None
    mass_kg: float
    squeeze_n: float
    offset_m: float | None = None

    def __post_init__(self):
        if self.test not in TESTS:
            raise ValueError(f"test must be one of {list(TESTS)}, got {self.test!r}")
        if self.test == "torsion" and not (self.offset_m is not None and math.isfinite(self.offset_m)
                                           and 0 < self.offset_m <= MAX_OFFSET_M):
            raise ValueError(f"torsion offset must be in (0, {MAX_OFFSET_M * 1000:g}] mm, got {self.offset_m!r}")
        if self.test != "torsion" and self.offset_m is not None:
            raise ValueError(f"only the torsion test takes an offset, got {self.offset_m!r} for {self.test!r}")
        if self.test in ("load", "torsion") and self.object not in LOAD_OBJECTS:
            raise ValueError(f"load objects are {list(LOAD_OBJECTS)}, got {self.object!r}")
        if self.test == "wedge" and not (self.alpha_deg is not None and 0 < self.alpha_deg <= ALPHA_MAX_DEG):
            raise ValueError(f"wedge alpha must be in (0, {ALPHA_MAX_DEG:g}] degrees, got {self.alpha_deg!r}")
        if not (math.isfinite(self.mass_kg) and 0 < self.mass_kg <= MASS_MAX_KG):
            raise ValueError(f"mass must be in (0, {MASS_MAX_KG:g}] kg, got {self.mass_kg}")
        if not (math.isfinite(self.squeeze_n) and 0 < self.squeeze_n <= MAX_SQUEEZE_N):
            raise ValueError(f"squeeze must be in (0, {MAX_SQUEEZE_N:g}] N, got {self.squeeze_n}")
        if self.test == "torsion":
            # the rules judge it at ABOVE × the bisected γ (torsion_rules): refused here rather than after
            # the bisection when that γ would be beyond what a GraspConfig takes
            need = TORSION_BOUND_SLACK * ABOVE * theory(self, 2 * self.squeeze_n)
            if need > MAX_WRENCH_TORSION_M:
                raise NoBoundary(
                    f"the torsion case ({self.object}, {self.mass_kg:g} kg, {self.offset_m * 1000:g} mm, "
                    f"{self.squeeze_n:g} N) needs γ ≈ {need / (TORSION_BOUND_SLACK * ABOVE) * 1000:.3g} mm; the "
                    f"rules would judge it at {ABOVE:g}× that, beyond wrench_torsion_m's "
                    f"{MAX_WRENCH_TORSION_M * 1000:g} mm (a lighter object, a smaller offset or a larger squeeze)")


@dataclass(frozen=True)
class Pinch:
    """The solved thumb–index pinch: hand angles (5, 4) rad, the pad config with both pads aimed
    along the pinch line, the line's direction ``u`` (palm frame, thumb → index), its midpoint
    ``mid`` between the pad surfaces (palm frame), and the largest angle (deg) between a pad's
    aimed axis and its palmar direction."""

    angles: np.ndarray
    pads: PadConfig
    u: np.ndarray
    mid: np.ndarray
    width_m: float
    aim_deg: float


# -- the pinch ----------------------------------------------------------------------------------
def solve_pinch(model: HandModel, width_m: float, base: PadConfig | None = None) -> Pinch:
    """Thumb and index angles whose pad spheres are ``width_m`` apart (surface to surface) with each
    pad's palmar side facing the other as closely as the joints allow; then both pad axes are set
    exactly along the line between the pad centres.

    A least-squares fit over the 8 thumb and index angles within their limits (the distance
    weighted as a constraint, the facing as a soft term), from :data:`PINCH_STARTS` seeded random
    starts (the thumb's reach makes the problem multi-modal).
    """
    if not (math.isfinite(width_m) and 0.005 < width_m < 0.15):
        raise ValueError(f"pinch width must be in (0.005, 0.15) m, got {width_m}")
    base = base or PadConfig()
    lim = model.limits
    lo, hi = lim[:2, :, 0].ravel() + PINCH_LIMIT_MARGIN_RAD, lim[:2, :, 1].ravel() - PINCH_LIMIT_MARGIN_RAD
    r = np.array([f.radius for f in model.fingers[:2]])
    q = np.zeros((5, 4))

    def unpack(x):
        qq = q.copy()
        qq[:2] = x.reshape(2, 4)
        return qq

    l3 = base.fraction * np.array([f.lengths[2] for f in model.fingers[:2]])

    def residual(x):
        origin, rot = distal_frames(model, unpack(x))
        c = origin[:2] + l3[:, None] * rot[:2, :, 2]
        d = c[1] - c[0]
        ln = np.linalg.norm(d)
        u = d / ln
        n_t, n_i = rot[0] @ [0, -1, 0], rot[1] @ [0, -1, 0]
        return np.concatenate([[PINCH_DISTANCE_WEIGHT * (ln - width_m - r.sum())], n_t - u, n_i + u])

    best = None
    rng = np.random.default_rng(PINCH_SEED)
    for _ in range(PINCH_STARTS):
        s = least_squares(residual, rng.uniform(lo, hi), bounds=(lo, hi))
        if best is None or s.cost < best.cost:
            best = s
        if best.cost < PINCH_GOOD_COST:
            break
    qq = unpack(best.x)
    c = pad_centres(model, qq, base.fraction)
    _, rot = distal_frames(model, qq)
    d = c[1] - c[0]
    ln = float(np.linalg.norm(d))
    if abs(ln - width_m - r.sum()) > 1e-4:
        raise ValueError(f"the hand cannot pinch {width_m * 1000:.0f} mm between thumb and index pads")
    u = d / ln
    axes = base.axis_array().copy()
    axes[0] = rot[0].T @ u
    axes[1] = rot[1].T @ -u
    aim = max(math.degrees(math.acos(min(1.0, float(axes[0] @ [0, -1, 0])))),
              math.degrees(math.acos(min(1.0, float(axes[1] @ [0, -1, 0])))))
    mid = c[0] + (r[0] + width_m / 2) * u
    return Pinch(qq, replace(base, axes=tuple(map(tuple, axes))), u, mid, float(width_m), aim)


def pinch_to_world(pinch: Pinch, centre=CENTRE) -> tuple[np.ndarray, np.ndarray]:
    """(palm position (3,), palm2world (3, 3)) putting the pinch line along world +x through
    ``centre`` with the palm above it (the object hangs below the palm)."""
    e1 = pinch.u
    v = -pinch.mid
    e3 = v - (v @ e1) * e1
    e3 /= np.linalg.norm(e3)
    e2 = np.cross(e3, e1)
    palm2world = np.stack([e1, e2, e3])  # rows: palm-frame vectors that become world x, y, z
    return np.asarray(centre, float) - palm2world @ pinch.mid, palm2world


# -- objects ------------------------------------------------------------------------------------
def _prism_vertices(alpha_deg: float) -> list[list[float]]:
    """A prism along y whose ±x faces lean by α toward each other at the top (+z): squeezed along
    x, Coulomb pushes it up unless μ ≥ tan α. Width WEDGE_WIDTH_M at z = 0 (the pad line)."""
    t = math.tan(math.radians(alpha_deg))
    h, w, d = WEDGE_HEIGHT_M / 2, WEDGE_WIDTH_M / 2, WEDGE_DEPTH_M / 2
    out = []
    for z in (-h, h):
        half = w - t * z
        for x in (-half, half):
            for y in (-d, d):
                out.append([x, y, z])
    return out


def wedge_pinch_width(model: HandModel, alpha_deg: float) -> float:
    """The pinch width (pad surface to surface along the pinch line) at which the thumb and index pad
    spheres, centred on the pad line, touch the faces of the wedge: WEDGE_WIDTH_M + (r_t + r_i)·(1/cos α
    − 1). A sphere touching a face that leans by α has its centre r/cos α from the face along the pinch
    line, not r. Pinched at WEDGE_WIDTH_M instead, each pad must retract r·(1/cos α − 1) to touch
    (3.2 mm at 40°, past its 3 mm travel, ``PadConfig.retract_m``): the wedge then jams between the
    pad joints' limits and the pads press 9–22 N for 1 N commanded (docs/physics_truth.md)."""
    r = sum(f.radius for f in model.fingers[:2])
    return WEDGE_WIDTH_M + r * (1.0 / math.cos(math.radians(alpha_deg)) - 1.0)


def _cylinder_vertices(radius: float, height: float, facets: int = CYLINDER_FACETS) -> list[list[float]]:
    """A prism of ``facets`` side facets about z whose facet centres lie at ``radius`` (the pads'
    width is 2·radius, as on the round cylinder) and one facet centred on +x and one on −x
    (``facets`` even): the pads, pressing along x, press at facet centres, where the facet's normal
    is the cylinder's radial normal."""
    if facets < 4 or facets % 2:
        raise ValueError(f"the cylinder hull needs an even number of facets >= 4, got {facets}")
    step = 2 * math.pi / facets
    corner = radius / math.cos(step / 2)
    return [[corner * math.cos(step * (k + 0.5)), corner * math.sin(step * (k + 0.5)), z]
            for k in range(facets) for z in (-height / 2, height / 2)]


def shape_of(case: Case) -> tuple[str, dict, float]:
    """(PyBullet shape kind — "box", "sphere", "hull" for the cylinder, "mesh" for the wedge —, its
    createCollisionShape arguments, width across the pads m: the wedge's at its pad line)."""
    if case.test == "wedge":
        return "mesh", {"shapeType": pybullet.GEOM_MESH, "vertices": _prism_vertices(case.alpha_deg)}, WEDGE_WIDTH_M
    spec = resolve_object(case.object)
    lo, hi = _bounds(spec)
    ext = hi - lo
    if case.object == "box":
        return "box", {"shapeType": pybullet.GEOM_BOX, "halfExtents": (ext / 2).tolist()}, float(ext[0])
    if case.object == "cylinder":  # axis vertical (z), the pads on its round side
        rad, height = _cylinder_size(ext)
        return "hull", {"shapeType": pybullet.GEOM_MESH, "vertices": _cylinder_vertices(rad, height)}, 2 * rad
    rad = float(ext.min() / 2)
    return "sphere", {"shapeType": pybullet.GEOM_SPHERE, "radius": rad}, 2 * rad


def _cylinder_size(ext: np.ndarray) -> tuple[float, float]:
    """(radius, height) m of the cylinder whose bounding box is ``ext`` (3,), its axis along z."""
    return float(min(ext[0], ext[1]) / 2), float(ext[2])


def implicit_cylinder(case: Case) -> dict:
    """The createCollisionShape arguments of PyBullet's implicit cylinder of the case's size: what the
    hull takes its mass properties from (:meth:`CheckWorld.cylinder_inertia`)."""
    lo, hi = _bounds(resolve_object(case.object))
    rad, height = _cylinder_size(hi - lo)
    return {"shapeType": pybullet.GEOM_CYLINDER, "radius": rad, "height": height}


def _bounds(spec: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    from ..objects.mesh import read_mesh

    m = read_mesh(spec.mesh)
    s = np.broadcast_to(np.asarray(spec.scale, float), (3,))
    return m.bounds[0] * s, m.bounds[1] * s


def hold_time(case: Case, config: FrictionCheckConfig, inertia_kgm2: float | None = None) -> float:
    """The hold long enough that at 1 % below the critical μ the object leaves ``slip_m`` twice over
    (≥ ``config.hold_s``, ≤ :data:`MAX_HOLD_S`). The slip acceleration there is 0.01·g for the load
    and 0.01·2N·sin α / m for the wedge (a heavy wedge under light pads creeps out slowly). Torsion:
    the angular acceleration 0.01·m·g·d / I (``inertia_kgm2``: about the pinch line) turns it by
    :data:`TORSION_SLIP_DEG` twice over."""
    if case.test == "torsion":
        if inertia_kgm2 is None:
            raise ValueError("the torsion hold time needs the object's inertia about the pinch line")
        alpha = 0.01 * case.mass_kg * GRAVITY * case.offset_m / inertia_kgm2
        return min(MAX_HOLD_S, max(config.hold_s, math.sqrt(2 * 2 * math.radians(TORSION_SLIP_DEG) / alpha)))
    if case.test == "load":
        a = 0.01 * GRAVITY
    else:
        a = 0.01 * 2 * case.squeeze_n * math.sin(math.radians(case.alpha_deg)) / case.mass_kg
    return min(MAX_HOLD_S, max(config.hold_s, math.sqrt(2 * 2 * config.slip_m / a)))


def theory(case: Case, normal_sum_n: float) -> float:
    """The critical value theory gives a case whose pads press with ΣN = ``normal_sum_n`` in all:
    load μ = m·g / ΣN, wedge μ = tan α (whatever the squeeze), torsion γ = m·g·d / ΣN (m)."""
    if case.test == "wedge":
        return math.tan(math.radians(case.alpha_deg))
    if case.test == "torsion":
        return case.mass_kg * GRAVITY * case.offset_m / normal_sum_n
    return case.mass_kg * GRAVITY / normal_sum_n


def torsion_mu(case: Case) -> float:
    """The lateral μ of a torsion case's object: :data:`TORSION_SLIDE_FACTOR` × what sliding needs
    with the commanded squeeze, at least 1."""
    return max(1.0, TORSION_SLIDE_FACTOR * case.mass_kg * GRAVITY / (2 * case.squeeze_n))


# -- one physics run ------------------------------------------------------------------------------
@dataclass
class Run:
    """The outcome of one run at one μ (torsion: γ): held, the mean pad forces (2,) N during the
    hold, the final contacts (for the rules), the mean pad forces (2,) N at the end of the supported
    squeeze (both pads commanded) and the largest turn of the object during the hold (deg)."""

    held: bool
    moved_m: float
    pad_forces_n: np.ndarray
    contacts: object = field(repr=False)
    squeeze_forces_n: np.ndarray | None = None
    turned_deg: float = 0.0


class CheckWorld:
    """One DIRECT world for one case (rebuilt for every μ: each run is history-free)."""

    def __init__(self, model: HandModel, case: Case, config: FrictionCheckConfig | None = None,
                 pinch: Pinch | None = None):
        self.model, self.case = model, case
        self.config = config or FrictionCheckConfig()
        self.kind, self.shape, width = shape_of(case)
        if case.test == "wedge":
            width = wedge_pinch_width(model, case.alpha_deg)
        self.pinch = pinch or solve_pinch(model, width)
        self.sim = Sim(SimConfig(timestep_s=self.config.timestep_s, solver_iterations=self.config.solver_iterations,
                                 gravity=0.0 if case.test == "wedge" else GRAVITY))
        self.palm_position, self.palm2world = pinch_to_world(self.pinch)
        self.hull_inertia = self.cylinder_inertia() if self.kind == "hull" else None
        self.inertia_kgm2 = None
        if case.test == "torsion":
            self.lateral_mu = torsion_mu(case)
            c, obj, _ = self._build(0.0)
            # about the pinch line (world x, through the shape's centre): PyBullet's own inertia about
            # the centre of mass plus the parallel-axis term
            self.inertia_kgm2 = float(c.getDynamicsInfo(obj, -1)[2][0]) + case.mass_kg * case.offset_m ** 2
        self.hold_s = hold_time(case, self.config, self.inertia_kgm2)

    def close(self) -> None:
        self.sim.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _frame(self) -> dict:
        """The collision frame: for torsion the shape stays centred on the pinch line while its centre
        of mass (the body's origin) moves off it by d."""
        return {"collisionFramePosition": [0.0, -self.case.offset_m, 0.0]} if self.case.test == "torsion" else {}

    def cylinder_inertia(self) -> list[float]:
        """The principal inertia (3,) kg·m² PyBullet gives its implicit cylinder of the case's size and
        collision frame: the hull replaces the cylinder's contact geometry, not its mass properties
        (PyBullet would give a hull its bounding box's inertia)."""
        c = self.sim.client
        body = c.createMultiBody(self.case.mass_kg, c.createCollisionShape(**implicit_cylinder(self.case), **self._frame()))
        inertia = [float(v) for v in c.getDynamicsInfo(body, -1)[2]]
        c.removeBody(body)
        return inertia

    def com(self) -> list[float]:
        """Where the object's centre of mass is put (world): :data:`CENTRE`, or for torsion
        ``offset_m`` beside it along world y (horizontal, across the pinch line along x)."""
        d = self.case.offset_m if self.case.test == "torsion" else 0.0
        return [CENTRE[0], CENTRE[1] + d, CENTRE[2]]

    def _build(self, mu: float):
        """The world at ``mu``: the object's lateral μ, or for torsion its spinning friction γ (m)."""
        sim, cfg = self.sim, self.config
        sim.reset()
        c = sim.client
        col = c.createCollisionShape(**self.shape, **self._frame())
        lateral, spinning = (self.lateral_mu, float(mu)) if self.case.test == "torsion" else (float(mu), 0.0)
        obj = c.createMultiBody(self.case.mass_kg, col, -1, basePosition=self.com())
        c.changeDynamics(obj, -1, lateralFriction=lateral, restitution=0.0, rollingFriction=0.0,
                         spinningFriction=spinning, linearDamping=0.0, angularDamping=0.0)
        if self.shape["shapeType"] == pybullet.GEOM_MESH:
            c.changeDynamics(obj, -1, collisionMargin=HULL_MARGIN_M)
        if self.hull_inertia is not None:
            c.changeDynamics(obj, -1, localInertiaDiagonal=self.hull_inertia)
        hcfg = HandBodyConfig(palm_max_force_n=cfg.palm_max_force_n, finger_max_torque_nm=cfg.finger_torque_nm)
        # a rigid hand at the pinch (fixed finger joints): the pads are the rig's only compliance
        # (with position motors the thumb chatters by ~0.03 rad under the squeeze and walks the
        # object out of the pinch: docs/physics_truth.md)
        hand = HandBody(sim, self.model, self.palm_position, self.palm2world, self.pinch.angles, hcfg,
                        pads=self.pinch.pads, frozen=True)
        # a two-pad rig: only the thumb and index pads touch the test object
        for link in range(-1, hand.n_joints):
            if link not in hand.pad_joints[:2]:
                c.setCollisionFilterPair(hand.body, obj, link, -1, 0)
        return c, obj, hand

    def run(self, mu: float) -> Run:
        """Squeeze, remove the support, hold: did the object stay (within ``slip_m``)?"""
        cfg = self.config
        c, obj, hand = self._build(mu)
        sq = PadSqueeze(hand)
        com = self.com()
        support = c.createConstraint(obj, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], com)
        c.changeConstraint(support, com, maxForce=1e4)
        f = np.zeros(5)
        f[:2] = self.case.squeeze_n
        sq.squeeze(f)
        n_ramp, n_sq = cfg.steps(cfg.ramp_s), cfg.steps(cfg.squeeze_s)
        n_avg = min(n_sq, cfg.steps(FORCE_AVERAGE_S))
        pressed = np.zeros(5)
        for k in range(n_sq):
            sq.scale = min(1.0, (k + 1) / n_ramp)
            sq.apply()
            c.stepSimulation()
            if k >= n_sq - n_avg:
                pressed += sq.pad_forces(obj)
        c.removeConstraint(support)
        pads = hand.pad_joints[:2]
        ref = self._relative(c, hand.body, obj, pads)
        q0 = c.getBasePositionAndOrientation(obj)[1]
        # the turn decides only the torsion test (the hand is rigid: the object's own turn is the slip)
        turn_limit = TORSION_SLIP_DEG if self.case.test == "torsion" else math.inf
        moved, turned, total, n, ran = 0.0, 0.0, np.zeros(5), cfg.steps(self.hold_s), 0
        for _ in range(n):
            sq.apply()
            c.stepSimulation()
            total += sq.pad_forces(obj)
            ran += 1
            moved = max(moved, math.dist(self._relative(c, hand.body, obj, pads), ref))
            turned = max(turned, quat_angle_deg(q0, c.getBasePositionAndOrientation(obj)[1]))
            if moved > cfg.slip_m or turned > turn_limit:
                break
        held = moved <= cfg.slip_m and turned <= turn_limit
        fc = contacts_from_pybullet(c.getContactPoints(bodyA=hand.body, bodyB=obj), obj, hand.link_map, hand.body)
        return Run(held, moved, total[:2] / ran, fc, pressed[:2] / n_avg, turned)

    @staticmethod
    def _relative(c, hand_id, obj, pads):
        """The object's origin relative to the midpoint of the two pads (world axes): slip between
        pads and object, not the fingers' own give under the load."""
        states = c.getLinkStates(hand_id, pads)
        mid = [(a + b) / 2 for a, b in zip(states[0][0], states[1][0])]
        op, _ = c.getBasePositionAndOrientation(obj)
        return [o - m for o, m in zip(op, mid)]


# -- a case -------------------------------------------------------------------------------------
def _no_boundary(case: Case, mu_max: float) -> str:
    return (f"the {case.test} case ({case.object}, {case.mass_kg:g} kg, {case.squeeze_n:g} N) does not hold "
            f"below μ = {mu_max:g}")


def critical_mu(world: CheckWorld, guess: float, rel_tol: float = MU_REL_TOL) -> tuple[float, Run]:
    """Bisect the object's μ between a slipping and a holding run to ``rel_tol``; returns
    (μ_physical, the run at the holding end)."""
    mu_max = world.config.mu_max
    lo, hi = BRACKET[0] * guess, min(mu_max, BRACKET[1] * guess)
    if lo >= hi:
        raise NoBoundary(_no_boundary(world.case, mu_max))
    hold = world.run(hi)
    while not hold.held:
        lo, hi = hi, hi * 1.6
        if hi > mu_max:
            raise NoBoundary(_no_boundary(world.case, mu_max))
        hold = world.run(hi)
    while lo > MU_MIN:
        r = world.run(lo)
        if not r.held:
            break
        hi, hold, lo = lo, r, lo / 1.6
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        r = world.run(mid)
        if r.held:
            hi, hold = mid, r
        else:
            lo = mid
    return 0.5 * (lo + hi), hold


def torsion_rules(rules: GraspConfig, torsion_m: float, friction: float) -> GraspConfig:
    """The configuration a torsion case is judged with: ``rules`` with the wrench LP on with soft
    fingers of γ = ``torsion_m``, and the torque rule on with the pad radius a whose (2/3)·μ·a is that
    γ at the object's ``friction`` (the torque about the pinch line is what the other rules cannot
    see); both must accept."""
    return replace(rules, wrench=True, wrench_torsion_m=float(torsion_m), torque=True,
                   torque_pad_radius_m=float(torsion_m) / (SOFT_FINGER_FACTOR * float(friction)))


def check_case(model: HandModel, case: Case, rules: GraspConfig | None = None,
               config: FrictionCheckConfig | None = None) -> dict:
    """One case's record (the ``cases`` entry of ``vgrasp friction-check --json``).

    A torsion case bisects the spinning friction γ (m): ``torsion_theory_m`` = m·g·d / ΣN_measured,
    ``torsion_physical_m`` and their ``ratio``; its ``mu_theory`` / ``mu_physical`` are null (the
    lateral μ is fixed, ``lateral_mu``) and the rules judge at 0.9 and 1.1 × γ_physical with
    :func:`torsion_rules`."""
    rules = rules or GraspConfig()
    torsion = case.test == "torsion"
    with CheckWorld(model, case, config) as world:
        mu_phys, hold = critical_mu(world, theory(case, 2 * case.squeeze_n))  # the commanded forces' theory
        forces = [float(v) for v in hold.pad_forces_n]
        mu_theory = theory(case, sum(forces))
        # the wedge: gravity off, the squeeze itself is the load
        disturbance = (0.0, 0.0, 0.0) if case.test == "wedge" else (0.0, 0.0, -case.mass_kg * GRAVITY)
        fc = hold.contacts
        com = tuple(world.com())

        def verdicts(cfg: GraspConfig) -> dict:
            out = {}
            for key, k in (("below", BELOW), ("above", ABOVE)):
                if torsion:
                    props, judged = ObjectProps(case.mass_kg, friction=world.lateral_mu, com=com), torsion_rules(cfg, k * mu_phys, world.lateral_mu)
                else:
                    props, judged = ObjectProps(case.mass_kg, friction=k * mu_phys), cfg
                out[key] = bool(evaluate(fc, props, judged, disturbance=disturbance).grasped)
            return out

        verdict = verdicts(rules)
        by_mode = {mode: verdicts(replace(rules, angle_mode=mode)) for mode in ANGLE_MODES}
        rec = {"test": case.test, "object": case.object, "alpha_deg": case.alpha_deg, "mass_kg": case.mass_kg,
               "squeeze_n": case.squeeze_n, "measured_normal_n": [round(v, 6) for v in forces],
               "mu_theory": None if torsion else _figures(mu_theory),
               "mu_physical": None if torsion else _figures(mu_phys),
               "ratio": _figures(mu_phys / mu_theory), "rules": verdict,
               "rules_right": verdict == RIGHT, "angle_mode": rules.angle_mode,
               "rules_by_angle_mode": by_mode,
               "pad_aim_deg": round(world.pinch.aim_deg, 3)}
        if torsion:
            rec.update(offset_m=case.offset_m, lateral_mu=round(world.lateral_mu, 6),
                       torsion_theory_m=round(mu_theory, 9), torsion_physical_m=round(mu_phys, 9),
                       turned_deg=round(hold.turned_deg, 6))
        return rec


def default_cases(objects=None, alphas=None, masses=None, squeezes=None, offsets=None, tests=None) -> list[Case]:
    """The cases for the given lists: load over objects × masses × squeezes and wedge over alphas ×
    masses × squeezes. With nothing given: box, cylinder and sphere at 0.05, 0.2 and 0.4 kg and
    wedges at 10°, 25° and 40° (0.1 kg), all at 5 N (the rules' finger_force).

    ``tests`` (default: load and wedge, or torsion alone when only ``offsets`` is given) picks the
    tests; torsion runs over objects × masses × offsets × squeezes (default: the three primitives,
    0.1 kg, a 10 mm offset)."""
    if tests is None:
        tests = ("torsion",) if offsets is not None and objects is None and alphas is None else DEFAULT_TESTS
        if offsets is not None and "torsion" not in tests:
            tests = (*tests, "torsion")
    bad = [t for t in tests if t not in TESTS]
    if bad:
        raise ValueError(f"tests must be among {list(TESTS)}, got {bad}")
    squeezes = [5.0] if squeezes is None else [float(v) for v in squeezes]
    if objects is None and masses is None:
        load = [Case("load", o, None, m, s) for o, m in zip(LOAD_OBJECTS, DEFAULT_MASSES_KG) for s in squeezes]
    else:
        objs = list(LOAD_OBJECTS if objects is None else objects)
        load = [Case("load", o, None, float(m), s) for o in objs for m in (masses or DEFAULT_MASSES_KG)
                for s in squeezes]
    wedge_masses = [DEFAULT_WEDGE_MASS_KG] if masses is None else [float(m) for m in masses]
    wedge = [Case("wedge", "prism", float(a), m, s) for a in (DEFAULT_ALPHAS_DEG if alphas is None else alphas)
             for m in wedge_masses for s in squeezes]
    torsion = [Case("torsion", o, None, float(m), s, float(d))
               for o in (LOAD_OBJECTS if objects is None else objects)
               for m in (masses or (DEFAULT_TORSION_MASS_KG,))
               for d in (offsets or DEFAULT_OFFSETS_M) for s in squeezes] if "torsion" in tests else []
    return (load if "load" in tests else []) + (wedge if "wedge" in tests else []) + \
        (torsion if "torsion" in tests else [])


#: Significant figures of the reported μ and ratio: relative, so that ``ratio`` is
#: ``mu_physical / mu_theory`` of the reported values to ~1e-9 at any μ (6 decimals were not, below μ 0.01).
FIGURES = 9


def _figures(x: float) -> float:
    return float(f"{x:.{FIGURES}g}")


def friction_check(model: HandModel, cases, rules: GraspConfig | None = None,
                   config: FrictionCheckConfig | None = None, on_case=None) -> dict:
    """All cases; ``{"cases": [...], "worst_ratio_dev": max |ratio − 1|}`` (+ ``rules_right``)."""
    out = []
    for i, case in enumerate(cases):
        out.append(check_case(model, case, rules, config))
        if on_case is not None:
            on_case(i + 1, len(cases))
    worst = max((abs(c["ratio"] - 1.0) for c in out), default=0.0)
    return {"cases": out, "worst_ratio_dev": round(worst, 6),
            "rules_right": all(c["rules_right"] for c in out),
            "rules_right_by_angle_mode": {m: all(c["rules_by_angle_mode"][m] == RIGHT for c in out) for m in ANGLE_MODES}}


__all__ = ["ANGLE_MODES", "Case", "CheckWorld", "FrictionCheckConfig", "NoBoundary", "Pinch", "TESTS", "check_case",
           "critical_mu", "default_cases", "friction_check", "implicit_cylinder", "pinch_to_world", "solve_pinch",
           "torsion_mu", "torsion_rules", "wedge_pinch_width"]
