"""Grasp candidates on a mesh: sampled palm poses, fingers closed kinematically until contact.

Everything is in the **object frame** (the mesh's frame; the object stands upright as its spec
defines, so its z axis is the world's up). No physics here.

A candidate is made in three steps (:class:`CandidateGenerator`):

1. **Palm orientation and position** — either *antipodal* (a pair of sampled surface points with
   nearly opposite normals, the second one found along the first one's inward normal; the hand is
   rotated so that its thumb→fingers closing direction lies along the pair, with a random roll
   about it, and its pinch centre is put at the pair's midpoint plus a small random offset), or an
   *approach* from a random direction on the sphere (the palm's front face aimed at the object's
   centre, random roll, the open hand then advanced along its palm normal until the first link
   touches — usually the palm: a power grasp once the fingers close).
2. **Clearance** — if the open hand intersects the object, it is backed off along its palm normal
   in steps until it is free (or dropped after :attr:`CandidateConfig.max_retreat_m`).
3. **Closing** — every finger (independently; fingers do not collide with each other) follows its
   closing synergy ``q(t) = q_open + t (q_closed − q_open)``, t ∈ [0, 1], in
   :attr:`CandidateConfig.close_steps` steps, then bisection, and stops at the first t where one of
   its capsules is within the contact tolerance of the mesh (or at t = 1).

Candidates with at least one finger in contact are kept. Candidate ``i`` of an object depends only on
``(seed, object name, i)``: any subset can be recomputed independently (the sweep's tasks do).

Hand poses can also come from a recording (:func:`candidates_from_recording`: a Leap recording or
the project's own format, via :func:`vgrasp.leap.playback.read_recording`) or from a candidates
file (:func:`load_candidates`, JSON lines written by :func:`save_candidates`).
"""
from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Iterable

import numpy as np

from ..configio import Config, integer, number
from ..errors import InputError
from ..hand.model import HandModel
from ..objects.geometry import ObjectGeometry
from ..units import quat_to_mat
from .fcl_contacts import CONTACT_TOLERANCE_M, HandMeshContacts
from .placement import SurfaceSDF, place_pads, rest_fingers

#: Fraction of the upper flexion limits a long finger reaches at t = 1 (a loose fist). Judgement call:
#: short of the limit so that the closing path stays inside the model's anatomical range.
FINGER_CLOSED_FRACTION = 0.9
#: The thumb's closed pose (t = 1) is searched on a grid within its limits so that its pad faces
#: the index pad along the line between them at these closures (a pinch that opens for objects of
#: ~7 to ~4 cm)...
OPPOSITION_CLOSURES = (0.15, 0.3)
#: ...and the two pads meet (closer than MEET_APERTURE_M) by this closure. Judgement calls checked
#: on the default hand (docs/tuning.md).
THUMB_TARGET_CLOSURE = 0.6
MEET_APERTURE_M = 0.025
#: Grid points per thumb joint in that search (9^4 = 6,561 poses, vectorised, once per hand model).
THUMB_GRID = 9
#: Closures tried, in order, for a finger that does not take part in the grasp: curled into the
#: palm, straight, half-way. The first at which it stays clear of the object is kept.
PARK_CLOSURES = (1.0, 0.0, 0.5)
#: The poses (closures) the placement solve keeps the other fingers clear of the object in, one
#: of them per finger (:func:`~vgrasp.geometry.placement.place_pads`'s ``rest``): open (they close
#: onto the object from there, or park straight) and curled (parked in the palm).
REST_CLOSURES = (0.0, 1.0)
#: The finger pad: this fraction along the distal bone (from its joint), on its palmar surface.
PAD_FRACTION = 0.6
#: Synergy step used to find the direction a pad moves when the finger closes.
PAD_DT = 1e-4
#: Closures tabulated to find the pinch aperture that fits an antipodal pair's width.
PINCH_TABLE_SIZE = 101
#: Finger sets closed when not all fingers close (thumb = 0): pinch, tripod, thumb + three, a single
#: finger, four fingers without the thumb, and (None) a random subset. Judgement call: the grasp
#: types a rule engine must tell apart, including ones it should reject.
GRASP_TYPES: tuple = ((0, 1), (0, 1, 2), (0, 1, 2, 3), (1,), (1, 2, 3, 4), None)
#: Surface samples of the placement solve's approximate signed distance (:class:`SurfaceSDF`): ~3 mm
#: apart on a 10 cm object.
SDF_SAMPLES = 3000
#: A normal ray (:func:`normal_ray_pairs`) starts this far inside the surface (m): past round-off,
#: well inside the thinnest shipped wall (5 mm).
RAY_START_M = 1e-5
CANDIDATE_FORMAT = "vgrasp-candidates"
SOURCES = ("antipodal", "approach", "recording", "file", "placed")
#: Placed grasps (pads put on an antipodal pair by inverse kinematics, :mod:`.placement`): the long
#: finger opposite the thumb, and which other long fingers then close onto the object along their
#: synergy (pinch, thumb–middle pinch, tripod, thumb + three, all five). Judgement call: the
#: precision and multi-finger grasps people use on objects of this size.
PLACED_TYPES: tuple = ((1, ()), (2, ()), (1, (2,)), (1, (2, 3)), (1, (2, 3, 4)))

#: Fewer antipodal pairs on faces than this and the flat-face test turns curvature-tolerant
#: (:func:`flat_points`' ``smooth_radius``). 50: every shipped object has ≥ 208 with the plain test
#: (seeds 0–19; so its candidates are unchanged), a round mesh such as pybullet_data's teddy has 1.
FEW_PAIRS = 50
#: R of the curvature-tolerant flat-face test: a fingertip pad (radius ~8–9 mm) rests on a surface at
#: least this round as on a face. 1 cm: judgement call, the fingertip's own radius.
SMOOTH_RADIUS_M = 0.01
#: Widest antipodal pair (m) the placement solve puts the thumb's and each long finger's pads on,
#: facing each other: measured on the default hand without an object (``place_pads`` on two points
#: with opposite normals, six palm rolls): thumb–index solved up to 8.5 cm (5 of 6 at 8.75 cm),
#: thumb–middle up to 8.0 cm (none at 8.25 cm). Wider pairs only waste solves.
PLACED_REACH_M = {1: 0.085, 2: 0.080}


#: Most attempts a candidate index may take (each an inverse-kinematics solve or a closing, ~1–10 ms):
#: 1,000, so an object where every attempt fails still costs seconds, not hours.
MAX_ATTEMPTS = 1000
#: Most surface samples: the antipodal pairs are found over all sample pairs at once (N² × 3 floats,
#: ~400 MB at 4,000; the default is 400).
MAX_SURFACE_SAMPLES = 4000


@dataclass(frozen=True)
class CandidateConfig(Config):
    """How candidates are sampled (lengths in m, angles in degrees).

    placed_fraction
        Share of candidates whose thumb and opposing finger pads are *placed* on an antipodal pair
        by inverse kinematics (:mod:`vgrasp.geometry.placement`): contacts that oppose by
        construction. The rest come from the closing sampler below (antipodal palm poses closed
        along the synergy, approaches, and the grasp families the rules must reject). 0.75:
        judgement call — a study needs both physics outcomes; on ``study_pads.toml`` placed
        candidates hold 52 %, the closing sampler's 3 %, and a placed index whose solves all fail
        falls back to the sampler, so 0.75 gives 27 % stable (0.6: 23 %) (docs/physics_truth.md).
    antipodal_fraction
        Of the closing sampler's candidates, the share made from antipodal surface pairs; the rest approach from a random
        direction. 0.75: judgement call — mostly grasps that have a chance, some that do not, so the
        physics ground truth has both outcomes.
    all_fingers_fraction
        Share of candidates that close all five fingers; the others close one of
        :data:`GRASP_TYPES` (pinch, tripod, ..., one finger). 0.4: judgement call.
    antipodal_angle_deg
        A surface pair is antipodal when its normals are within this angle of opposite and the
        segment between the points within it of the first inward normal. 25°: the friction-cone
        half-angle of μ ≈ 0.47 (atan μ), mid-range of the shipped materials.
    surface_samples
        Surface points sampled (area-weighted) per object to find antipodal pairs.
    max_width_m
        Widest pair used: the open thumb–index aperture of the default hand is ~0.10 m.
    edge_clearance_m, flat_angle_deg
        Pair points must be on a face: no sampled neighbour within ``edge_clearance_m`` (a
        fingertip's radius, ~1 cm, plus 2 mm) has a normal more than ``flat_angle_deg`` away.
        A fingertip on an edge slides off in physics. Where this leaves fewer than
        :data:`FEW_PAIRS` antipodal pairs (a round mesh), the curvature-tolerant test of
        :func:`flat_points` (R = :data:`SMOOTH_RADIUS_M`) is used instead
        (:attr:`CandidateGenerator.smooth_radius`).
    preshape_margin
        An antipodal grasp starts pre-shaped: closed to this much (synergy units) short of the
        closure at which the thumb and index pads are as far apart as the pair is wide.
    offset_m
        Random offset (uniform in a cube of this half-size) of the pinch centre from the pair's
        midpoint, so that grasps are not all perfectly centred.
    depth_m
        Random shift (uniform ± this) of the palm along its normal before clearance: palm grasps
        and fingertip grasps both occur.
    close_steps, bisect_steps
        Closing resolution: ``close_steps`` steps over t ∈ [0, 1], then ``bisect_steps`` halvings
        (20 and 6: ~0.2 mm at a fingertip).
    retreat_step_m, max_retreat_m
        Clearance steps along the palm normal, and the most a pose may be backed off.
    approach_start_m
        An approach starts this far beyond the object's bounding sphere.
    max_attempts
        Tries per candidate index before it is given up (the index then has no candidate).
    placed_attempts
        Of those, the placement solves tried for a placed index before it falls back to the
        closing sampler (6: the solve succeeds on ~25–100 % of pairs, fewest on boxes).
    tolerance_m
        Contact distance tolerance (:data:`~vgrasp.geometry.fcl_contacts.CONTACT_TOLERANCE_M`).
    """

    what = "candidate"

    placed_fraction: float = number(0.75, ge=0, le=1)
    antipodal_fraction: float = number(0.75, ge=0, le=1)
    all_fingers_fraction: float = number(0.4, ge=0, le=1)
    antipodal_angle_deg: float = number(25.0, gt=0, lt=90, unit="degrees")
    surface_samples: int = integer(400, ge=1, le=MAX_SURFACE_SAMPLES)
    max_width_m: float = number(0.10, gt=0, unit="m")
    edge_clearance_m: float = number(0.012, gt=0, unit="m")
    flat_angle_deg: float = number(30.0, gt=0, lt=180, unit="degrees")
    preshape_margin: float = number(0.15, ge=0, le=1)
    offset_m: float = number(0.005, ge=0, lt=0.2, unit="m")
    depth_m: float = number(0.03, ge=0, lt=0.2, unit="m")
    close_steps: int = integer(20, ge=1)
    bisect_steps: int = integer(6, ge=0)
    retreat_step_m: float = number(0.004, gt=0, unit="m")
    max_retreat_m: float = number(0.12, gt=0, unit="m")
    approach_start_m: float = number(0.12, gt=0, unit="m")
    max_attempts: int = integer(12, ge=1, le=MAX_ATTEMPTS)
    placed_attempts: int = integer(6, ge=1, le=MAX_ATTEMPTS)
    tolerance_m: float = number(CONTACT_TOLERANCE_M, ge=0, lt=0.2, unit="m")


@dataclass(frozen=True, eq=False)
class GraspCandidate:
    """A hand pose on an object (object frame).

    object : str; index : int (position in its object's candidate sequence);
    palm_position : (3,) m; palm2world : (3, 3) palm axes in the object frame (columns x, y, z);
    angles : (5, 4) rad; closure : (5,) synergy parameter t per finger (NaN when not closed here);
    source : one of :data:`SOURCES`; note : free text (e.g. the frame of a recording);
    pads : (5, 2) per finger the pad synthesis placed, ``(s, roll rad)`` (:mod:`vgrasp.hand.pads`),
    NaN where it placed none (every finger of an unplaced candidate). The physics ground truth presses
    a placed finger's pad exactly there.
    """

    object: str
    index: int
    palm_position: np.ndarray
    palm2world: np.ndarray
    angles: np.ndarray
    closure: np.ndarray = field(default_factory=lambda: np.full(5, np.nan))
    source: str = "antipodal"
    note: str = ""
    pads: np.ndarray = field(default_factory=lambda: np.full((5, 2), np.nan))

    def __post_init__(self):
        p = np.array(self.palm_position, dtype=float)
        r = np.array(self.palm2world, dtype=float)
        q = np.array(self.angles, dtype=float)
        t = np.array(self.closure, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"palm_position must be 3 finite numbers (m), got {np.asarray(self.palm_position).tolist()}")
        if r.shape != (3, 3) or not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ValueError(f"palm2world must be a rotation matrix, got {np.round(r, 4).tolist()}")
        if q.shape != (5, 4) or not np.all(np.isfinite(q)):
            raise ValueError(f"angles must be finite with shape (5, 4) rad, got shape {q.shape}")
        if t.shape != (5,):
            raise ValueError(f"closure must have 5 entries, got shape {t.shape}")
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")
        pd = np.array(self.pads, dtype=float)
        if pd.shape != (5, 2) or np.any(np.isnan(pd[:, 0]) != np.isnan(pd[:, 1])) or np.any(np.isinf(pd)) \
                or np.any((pd[:, 0] < 0) | (pd[:, 0] > 1)):
            raise ValueError(f"pads must be (5, 2) rows (s in [0, 1], roll rad) or NaN rows, got {pd.tolist()}")
        for name, a in (("palm_position", p), ("palm2world", r), ("angles", q), ("closure", t), ("pads", pd)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def to_dict(self) -> dict:
        return {"object": self.object, "index": self.index, "source": self.source, "note": self.note,
                "palm_position": self.palm_position.tolist(), "palm2world": self.palm2world.tolist(),
                "angles": self.angles.tolist(),
                "closure": [None if v != v else float(v) for v in self.closure.tolist()],
                **({"pads": [None if s != s else [s, r] for s, r in self.pads.tolist()]}
                   if not np.all(np.isnan(self.pads)) else {})}

    @classmethod
    def from_dict(cls, d: dict) -> "GraspCandidate":
        try:
            closure = [np.nan if v is None else v for v in d.get("closure", [None] * 5)]
            pads = [[np.nan, np.nan] if v is None else v for v in d.get("pads", [None] * 5)]
            return cls(object=str(d["object"]), index=int(d["index"]), palm_position=d["palm_position"],
                       palm2world=d["palm2world"], angles=d["angles"], closure=closure,
                       source=d.get("source", "file"), note=d.get("note", ""), pads=pads)
        except KeyError as e:
            raise ValueError(f"candidate record lacks {e.args[0]!r}") from None


class ClosingSynergy:
    """Per-finger closing paths of a hand model: ``q(t) = q_open + t (q_closed − q_open)``.

    Long fingers: open = all zero, closed = :data:`FINGER_CLOSED_FRACTION` of the upper flexion
    limits (abduction 0). Thumb: open = zero; closed = the thumb pose (grid search within its limits)
    whose pad opposes the index pad while the two close (:meth:`_thumb_closed`).
    """

    def __init__(self, model: HandModel):
        self.model = model
        lim = model.limits
        q_open = np.zeros((5, 4))
        q_closed = np.zeros((5, 4))
        q_closed[1:, 1:] = FINGER_CLOSED_FRACTION * lim[1:, 1:, 1]
        self.q_open, self.q_closed = q_open, q_closed
        self.delta = q_closed - q_open
        q_closed[0] = self._thumb_closed()
        self.q_closed = q_closed
        self.delta = q_closed - q_open

    def _thumb_closed(self) -> np.ndarray:
        """The thumb's t = 1 pose: the grid pose within its limits whose pad best faces the index
        pad along the line between them at the closures :data:`OPPOSITION_CLOSURES`, and which meets
        it (pads within :data:`MEET_APERTURE_M`) by closure :data:`THUMB_TARGET_CLOSURE`."""
        model = self.model
        lim = model.limits[0]
        grids = [np.linspace(lim[k, 0], lim[k, 1], THUMB_GRID) for k in range(4)]
        cand = np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, 4)  # (n, 4)
        r = model.fingers[0].radius
        cost = np.zeros(len(cand))
        for t in OPPOSITION_CLOSURES + (THUMB_TARGET_CLOSURE,):
            pi, ni = self.pads(np.array([0.0, t, t, t, t]))  # index pad (the thumb entry is unused)
            pt, nt = _pad_batch(model, 0, t * cand, (t + PAD_DT) * cand, r)
            v = pi[1] - pt
            ap = np.linalg.norm(v, axis=1)
            d = v / np.maximum(ap, 1e-9)[:, None]
            if t == THUMB_TARGET_CLOSURE:
                cost += np.maximum(0.0, ap - MEET_APERTURE_M) / MEET_APERTURE_M
            else:
                cost += (1.0 - np.einsum("nk,nk->n", d, nt)) + (1.0 + d @ ni[1])
        return cand[int(np.argmin(cost))]

    def angles(self, t) -> np.ndarray:
        """(5, 4) rad for closures ``t`` (5,) (or one number for all fingers)."""
        t = np.broadcast_to(np.asarray(t, dtype=float), (5,))
        return self.q_open + t[:, None] * self.delta

    def pads(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Finger-pad points (5, 3) and pad normals (5, 3) in the palm frame at closures ``t``.

        The pad is the surface of the distal capsule at :data:`PAD_FRACTION` of its length on the
        side it moves toward when the finger closes (the closing motion's component perpendicular
        to the bone; for the thumb, whose opposition runs against its flexion axis, this is what
        finds the right side).
        """
        t = np.broadcast_to(np.asarray(t, dtype=float), (5,))
        pts = self.model.fk(self.angles(t))  # (5, 4, 3)
        ahead = self.model.fk(self.angles(t + PAD_DT))
        out_p, out_n = np.empty((5, 3)), np.empty((5, 3))
        for f, fg in enumerate(self.model.fingers):
            axis = pts[f, 3] - pts[f, 2]
            axis /= np.linalg.norm(axis)
            mid = pts[f, 2] + PAD_FRACTION * (pts[f, 3] - pts[f, 2])
            move = ahead[f, 2] + PAD_FRACTION * (ahead[f, 3] - ahead[f, 2]) - mid
            n = move - (move @ axis) * axis
            ln = np.linalg.norm(n)
            if ln < 1e-12:  # the distal bone does not move sideways: take its flexion direction
                n = np.cross(axis, fg.root_rotation[:, 0])
                ln = np.linalg.norm(n)
            n /= ln
            out_p[f] = mid + fg.radius * n
            out_n[f] = n
        return out_p, out_n

    @cached_property
    def _pinch_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ts = np.linspace(0.0, 1.0, PINCH_TABLE_SIZE)
        centres, dirs, apertures = [], [], []
        for t in ts:
            p, n = self.pads(t)
            # the closing direction both pads face equally: the bisector of thumb pad normal and
            # reversed index pad normal (the pads are not exactly opposed along the synergy)
            d = n[0] - n[1]
            d /= max(float(np.linalg.norm(d)), 1e-9)
            centres.append((p[0] + p[1]) / 2)
            apertures.append(float((p[1] - p[0]) @ d))
            dirs.append(d)
        return np.array(apertures), np.array(centres), np.array(dirs)

    def pinch_frame(self, width: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(pinch centre (3,), closing direction (3,), closure t) in the palm frame at the closure where
        the thumb and index pads are ``width`` apart along the closing direction (the widest or
        narrowest pose when out of range). The closing direction is the bisector of the thumb pad's
        normal and the reversed index pad's normal, so both pads meet an antipodal pair's faces at the
        same angle."""
        ap, cen, dirs = self._pinch_table
        order = np.argsort(ap)
        k = int(np.clip(np.searchsorted(ap[order], width), 0, len(ap) - 1))
        i = int(order[k])
        return cen[i], dirs[i], float(i / (len(ap) - 1))


def _links_of(active: np.ndarray) -> list[int]:
    """fcl link indices of the palm and the active fingers' bones."""
    return [3 * f + k for f in np.nonzero(active)[0].tolist() for k in range(3)] + [15]


def _finger_points(model: HandModel, finger: int, q: np.ndarray) -> np.ndarray:
    """Joint points (n, 4, 3) (root, pip, dip, tip) in the palm frame of one finger at n angle rows
    ``q`` (n, 4) — the model's forward kinematics, batched."""
    f = model.fingers[finger]
    a = q[:, 0]
    phi = np.cumsum(q[:, 1:], axis=1)
    d = np.stack([np.sin(a)[:, None] * np.cos(phi), -np.sin(phi), np.cos(a)[:, None] * np.cos(phi)], axis=-1)
    pts = np.concatenate([np.zeros((len(q), 1, 3)), np.cumsum(d * f.lengths[None, :, None], axis=1)], axis=1)
    return pts @ f.root_rotation.T + f.root_position


def _pad_batch(model: HandModel, finger: int, q: np.ndarray, q_ahead: np.ndarray, radius: float):
    """Pad points and normals (n, 3) of one finger at poses ``q`` (see :meth:`ClosingSynergy.pads`)."""
    p, pa = _finger_points(model, finger, q), _finger_points(model, finger, q_ahead)
    axis = p[:, 3] - p[:, 2]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    mid = p[:, 2] + PAD_FRACTION * (p[:, 3] - p[:, 2])
    move = pa[:, 2] + PAD_FRACTION * (pa[:, 3] - pa[:, 2]) - mid
    n = move - np.einsum("nk,nk->n", move, axis)[:, None] * axis
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(ln > 1e-12, n / np.maximum(ln, 1e-12), 0.0)
    return mid + radius * n, n


_SYNERGIES: dict[int, tuple[HandModel, "ClosingSynergy"]] = {}


def synergy_for(model: HandModel) -> "ClosingSynergy":
    """The :class:`ClosingSynergy` of a model, computed once per model object."""
    hit = _SYNERGIES.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, ClosingSynergy(model))
        _SYNERGIES[id(model)] = hit
    return hit[1]


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b``."""
    v = np.cross(a, b)
    c = float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # opposite: rotate by π about any axis perpendicular to a
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        perp /= np.linalg.norm(perp)
        return 2 * np.outer(perp, perp) - np.eye(3)
    k = v / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    ang = math.atan2(s, c)
    return np.eye(3) + math.sin(ang) * kx + (1 - math.cos(ang)) * (kx @ kx)


def _axis_angle(axis: np.ndarray, ang: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(ang) * kx + (1 - math.cos(ang)) * (kx @ kx)


def _unit_sphere(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def object_seed(seed: int, name: str, index: int) -> list[int]:
    """The RNG seed sequence of candidate ``index`` of object ``name``."""
    return [int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode("utf-8")), int(index)]


def sample_surface(geometry: ObjectGeometry, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-weighted surface points (n, 3) m and their outward face normals (n, 3)."""
    v, f = geometry.vertices, geometry.faces
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    idx = rng.choice(len(f), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s1 = np.sqrt(r1)
    w = np.stack([1 - s1, s1 * (1 - r2), s1 * r2], axis=1)
    pts = np.einsum("nk,nkj->nj", w, tri[idx])
    return pts, geometry.face_normals[idx]


def flat_points(points: np.ndarray, normals: np.ndarray, radius: float, angle_deg: float,
                query: tuple[np.ndarray, np.ndarray] | None = None, smooth_radius: float | None = None
                ) -> np.ndarray:
    """(n,) bool: sampled points whose neighbours within ``radius`` all have normals within
    ``angle_deg`` of their own — points on a face, not on an edge or a corner (where a fingertip
    would slip off). A neighbour whose normal is within ``angle_deg`` of *opposite* is the far side
    of a wall thinner than ``radius`` (a tray's floor, a board, a mug's wall), not an edge, and does
    not count. ``query``: (points, normals) judged against the samples instead of the samples
    themselves.

    ``smooth_radius`` R (m), the curvature-tolerant test: a neighbour at distance d may also differ
    by the d/R radians a round surface of radius R turns through there, so a surface at least as
    round as R passes while an edge (a jump in the normal at small d) still fails
    (:data:`SMOOTH_RADIUS_M`; None, the default, is the plain test)."""
    qp, qn = (points, normals) if query is None else query
    d = np.linalg.norm(points[None, :, :] - qp[:, None, :], axis=2)
    cosang = qn @ normals.T
    c = math.cos(math.radians(angle_deg))
    if smooth_radius is None:
        bad = (d < radius) & (cosang < c) & (cosang > -c)
    else:
        allowed = np.minimum(math.radians(angle_deg) + d / smooth_radius, math.pi)
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        bad = (d < radius) & (ang > allowed) & (cosang > -c)
    return ~bad.any(axis=1)


def normal_ray_pairs(geometry: ObjectGeometry, points: np.ndarray, normals: np.ndarray, usable: np.ndarray,
                     angle_deg: float, max_width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The point each ``usable`` sample's inward normal leaves the object at, where that point is
    antipodal to it (its normal within ``angle_deg`` of opposite) and closer than ``max_width``.

    Sampled pairs (:func:`antipodal_pairs`) need a sample within the cone of the first one's
    inward normal: across a wall thinner than the sample spacing (a 5 mm tray floor, a 12 mm
    board) there is almost never one. Returns (k,) indices into ``points``, the exit points (k, 3)
    and their outward normals (k, 3).
    """
    idx = np.nonzero(usable)[0]
    if len(idx) == 0:
        return np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3))
    # start just inside the surface so the ray does not hit its own face
    origins = points[idx] - normals[idx] * RAY_START_M
    loc, ray, tri = geometry.mesh.ray.intersects_location(origins, -normals[idx], multiple_hits=False)
    if len(ray) == 0:
        return np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3))
    hit_n = geometry.face_normals[tri]
    src = idx[ray]
    width = np.linalg.norm(loc - points[src], axis=1)
    ok = (np.einsum("kj,kj->k", hit_n, normals[src]) <= -math.cos(math.radians(angle_deg))) \
        & (width <= max_width) & (width > RAY_START_M)
    return src[ok], loc[ok], hit_n[ok]


def antipodal_pairs(points: np.ndarray, normals: np.ndarray, angle_deg: float, max_width: float,
                    usable: np.ndarray | None = None) -> np.ndarray:
    """Index pairs (k, 2) ``(i, j)`` whose normals are within ``angle_deg`` of opposite, with ``j``
    within that angle of ``i``'s inward normal and closer than ``max_width`` (both ``usable``)."""
    c = math.cos(math.radians(angle_deg))
    d = points[None, :, :] - points[:, None, :]  # (i, j) = p_j − p_i
    dist = np.linalg.norm(d, axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = -np.einsum("ijk,ik->ij", d, normals) / dist
    opp = normals @ normals.T
    ok = (opp <= -c) & (along >= c) & (dist <= max_width) & (dist > 1e-6)
    if usable is not None:
        ok &= usable[:, None] & usable[None, :]
    return np.argwhere(ok)


class CandidateGenerator:
    """Makes grasp candidates of one object for one hand model (see the module docstring).

    Parameters
    ----------
    geometry : ObjectGeometry
    model : HandModel
    config : CandidateConfig
    seed : int
        Together with the object's name and the candidate index, decides every random choice.
    """

    def __init__(self, geometry: ObjectGeometry, model: HandModel, config: CandidateConfig | None = None,
                 seed: int = 0):
        self.geometry = geometry
        self.model = model
        self.config = config or CandidateConfig()
        self.seed = int(seed)
        self.contacts = HandMeshContacts(model, geometry, self.config.tolerance_m)
        self.synergy = synergy_for(model)
        rng = np.random.default_rng(object_seed(self.seed, geometry.name, -1 & 0xFFFFFFFF))
        self.surface_points, self.surface_normals = sample_surface(geometry, self.config.surface_samples, rng)
        samples = self.surface_points, self.surface_normals
        self.smooth_radius = None  # the plain flat-face test ...
        self.surface_points, self.surface_normals, self.flat, self.pairs = self._face_pairs(*samples, None)
        if len(self.pairs) < FEW_PAIRS:
            # ... unless it leaves a round object (a teddy: 1 pair) almost no faces: the
            # curvature-tolerant one (docs/physics_truth.md, "Meshes the project does not ship")
            self.smooth_radius = SMOOTH_RADIUS_M
            self.surface_points, self.surface_normals, self.flat, self.pairs = self._face_pairs(
                *samples, self.smooth_radius)
        # the placement solve's approximate signed distance, from its own denser samples
        sdf_rng = np.random.default_rng(object_seed(self.seed, geometry.name, -2 & 0xFFFFFFFF))
        self.sdf = SurfaceSDF(*sample_surface(geometry, SDF_SAMPLES, sdf_rng))
        lo, hi = geometry.bounds
        self.centre = (lo + hi) / 2
        self.radius = float(np.linalg.norm(hi - lo) / 2)

    def _face_pairs(self, points, normals, smooth_radius):
        """(points, normals, flat, pairs): the samples' face points (:func:`flat_points`) and their
        antipodal pairs, plus each face point with the point its inward normal leaves the object at
        (appended to the samples) when that one is on a face too — the pairs across thin walls."""
        cfg = self.config
        flat = flat_points(points, normals, cfg.edge_clearance_m, cfg.flat_angle_deg, smooth_radius=smooth_radius)
        pairs = antipodal_pairs(points, normals, cfg.antipodal_angle_deg, cfg.max_width_m, flat)
        src, hit_p, hit_n = normal_ray_pairs(self.geometry, points, normals, flat, cfg.antipodal_angle_deg,
                                             cfg.max_width_m)
        keep = flat_points(points, normals, cfg.edge_clearance_m, cfg.flat_angle_deg, query=(hit_p, hit_n),
                           smooth_radius=smooth_radius)
        n0 = len(points)
        ray_pairs = np.stack([src[keep], n0 + np.arange(int(keep.sum()))], axis=1)
        return (np.concatenate([points, hit_p[keep]]), np.concatenate([normals, hit_n[keep]]),
                np.concatenate([flat, np.ones(int(keep.sum()), bool)]),
                np.concatenate([pairs, ray_pairs.reshape(-1, 2)]).astype(int))

    @cached_property
    def placed_pairs(self) -> np.ndarray:
        """The antipodal pairs placement draws from: those within the thumb–index reach
        (:data:`PLACED_REACH_M`)."""
        w = np.linalg.norm(self.surface_points[self.pairs[:, 1]] - self.surface_points[self.pairs[:, 0]], axis=1)
        return self.pairs[w <= max(PLACED_REACH_M.values())]

    # -- one candidate ------------------------------------------------------------------------------
    def candidate(self, index: int) -> GraspCandidate | None:
        """Candidate ``index`` (None when no attempt produced a finger contact)."""
        rng = np.random.default_rng(object_seed(self.seed, self.geometry.name, index))
        # no draw when placement is off, so a closing-sampler-only config keeps its candidates
        placed = self.config.placed_fraction > 0 and len(self.pairs) > 0 and rng.random() < self.config.placed_fraction
        for attempt in range(self.config.max_attempts):
            if placed and attempt < self.config.placed_attempts:
                c = self._placed(rng, int(index))
                if c is not None:
                    return c
                continue
            use_pair = len(self.pairs) > 0 and rng.random() < self.config.antipodal_fraction
            active = self._active(rng)
            links = _links_of(active)
            pose = self._antipodal_pose(rng, links) if use_pair else self._approach_pose(rng, links)
            if pose is None:
                continue
            pos, rot, pre = pose
            t = self.close(pos, rot, active, pre)
            if not self._park(t, active, pos, rot):
                continue
            q = self.synergy.angles(t)
            fc = self.contacts.finger_contacts(q, pos, rot)
            if len(fc) == 0:
                continue
            return GraspCandidate(self.geometry.name, int(index), pos, rot, q, t,
                                  "antipodal" if use_pair else "approach")
        return None

    def _placed(self, rng, index: int) -> GraspCandidate | None:
        """One attempt at a placed grasp (see :data:`PLACED_TYPES`): the thumb's and a long finger's
        pads solved onto an antipodal pair, further fingers closed onto the object, the rest parked;
        kept only when no link is deeper than 1 mm and both pads are within 1 mm of the surface."""
        pairs = self.placed_pairs
        if len(pairs) == 0:
            return None
        i, j = pairs[int(rng.integers(len(pairs)))]
        if rng.random() < 0.5:  # the thumb on either point
            i, j = j, i
        partner, extra = PLACED_TYPES[int(rng.integers(len(PLACED_TYPES)))]
        p_t, p_f = self.surface_points[i], self.surface_points[j]
        n_t, n_f = self.surface_normals[i], self.surface_normals[j]
        width = float(np.linalg.norm(p_f - p_t))
        if width > PLACED_REACH_M[partner]:
            partner = 1  # beyond the middle finger's reach: the index takes it
        q_start = self.synergy.angles(self.synergy.pinch_frame(width)[2])
        others = rest_fingers((0, partner))
        rest = np.stack([self.model.fk(self.synergy.angles(tc))[others] for tc in REST_CLOSURES])
        sol = place_pads(self.model, (0, partner), np.stack([p_t, p_f]), np.stack([n_t, n_f]),
                         rng.uniform(0, 2 * math.pi), q_start[[0, partner]], self.sdf, rest)
        if not sol.solved:
            return None
        pos, rot = sol.palm_position, sol.palm2world
        active = np.zeros(5, bool)
        active[[0, partner, *extra]] = True
        q = self.synergy.angles(0.0).copy()
        t = np.full(5, np.nan)
        q[0], q[partner] = sol.angles[0], sol.angles[1]
        if extra:
            mask = np.zeros(5, bool)
            mask[list(extra)] = True
            tc = self.close(pos, rot, mask)
            for f in extra:
                qf = self.synergy.q_open[f] + tc[f] * self.synergy.delta[f]
                if tc[f] == 0.0 and self.contacts.finger_distance(f, qf, pos, rot) < 0:
                    active[f] = False  # in the object already when open: parked instead
                    continue
                q[f] = qf
                t[f] = tc[f]
        for f in np.nonzero(~active)[0].tolist():
            tf = self._park_closure(f, pos, rot)
            if tf is None:
                # no clear parking pose (a finger beside the pinch on a large object): it rests on
                # the object instead, closed along its synergy until it touches
                tf = float(self.close(pos, rot, np.arange(5) == f)[f])
                if tf == 0.0 and self.contacts.finger_distance(
                        f, self.synergy.q_open[f], pos, rot) < 0:
                    return None  # in the object already when open
            q[f] = self.synergy.q_open[f] + tf * self.synergy.delta[f]
            t[f] = tf
        if not self.acceptable(q, pos, rot, (0, partner)):
            return None
        pads = np.full((5, 2), np.nan)
        pads[[0, partner]] = np.stack([sol.pad_s, sol.pad_roll], axis=1)
        return GraspCandidate(self.geometry.name, index, pos, rot, q, t, "placed", pads=pads)

    def acceptable(self, q, pos, rot, pads=()) -> bool:
        """The synthesis's geometric checks: no link deeper than 1 mm in the object (nor wholly
        inside it), and the distal capsule of every finger in ``pads`` within the contact tolerance
        (1 mm) of the surface."""
        c = self.contacts
        if c.penetrating_links(q, pos, rot):
            return False
        centres, _ = c.link_poses(q, pos, rot)
        if self._inside(centres):
            return False
        d = c.distances(q, pos, rot, links=[3 * f + 2 for f in pads])
        return bool(np.all(d[[3 * f + 2 for f in pads]] <= self.config.tolerance_m))

    def _inside(self, points) -> bool:
        """Whether any of ``points`` lies inside the (closed) mesh — a link wholly inside touches no
        triangle, so the surface queries alone would miss it."""
        mesh = self.geometry.mesh
        if not mesh.is_watertight:
            return False
        lo, hi = self.geometry.bounds
        pts = np.asarray(points)
        near = np.all((pts >= lo) & (pts <= hi), axis=1)
        return bool(near.any() and mesh.contains(pts[near]).any())

    def _park(self, t: np.ndarray, active: np.ndarray, pos, rot) -> bool:
        """Put each finger that does not close where it stays clear of the object
        (:data:`PARK_CLOSURES` in order); False when one cannot be."""
        for f in np.nonzero(~active)[0].tolist():
            tc = self._park_closure(f, pos, rot)
            if tc is None:
                return False
            t[f] = tc
        return True

    def _park_closure(self, f: int, pos, rot) -> float | None:
        """The first of :data:`PARK_CLOSURES` at which finger ``f`` stays clear of the object."""
        syn = self.synergy
        for tc in PARK_CLOSURES:
            if not self.contacts.finger_touching(f, syn.q_open[f] + tc * syn.delta[f], pos, rot):
                return tc
        return None

    def _active(self, rng) -> np.ndarray:
        """Which fingers close: all of them (``all_fingers_fraction``), else a random grasp type."""
        if rng.random() < self.config.all_fingers_fraction:
            return np.ones(5, bool)
        kind = GRASP_TYPES[int(rng.integers(len(GRASP_TYPES)))]
        if kind is None:  # a random non-empty subset
            m = rng.random(5) < 0.5
            m[int(rng.integers(5))] = True
            return m
        return np.array([f in kind for f in range(5)])

    def candidates(self, n: int, start: int = 0) -> list[GraspCandidate]:
        """Candidates for indices ``start .. start + n − 1`` (indices without one are skipped)."""
        out = []
        for i in range(start, start + n):
            c = self.candidate(i)
            if c is not None:
                out.append(c)
        return out

    # -- poses --------------------------------------------------------------------------------------
    def _antipodal_pose(self, rng, links) -> tuple[np.ndarray, np.ndarray] | None:
        i, j = self.pairs[int(rng.integers(len(self.pairs)))]
        p1, p2 = self.surface_points[i], self.surface_points[j]
        u = (p2 - p1) / np.linalg.norm(p2 - p1)
        if rng.random() < 0.5:  # the thumb on either side
            p1, p2, u = p2, p1, -u
        centre_p, u_p, t_fit = self.synergy.pinch_frame(float(np.linalg.norm(p2 - p1)))
        rot = _axis_angle(u, rng.uniform(0, 2 * math.pi)) @ _rotation_between(u_p, u)
        c = (p1 + p2) / 2 + rng.uniform(-self.config.offset_m, self.config.offset_m, 3)
        pos = c - rot @ centre_p + rot[:, 1] * rng.uniform(-self.config.depth_m, self.config.depth_m)
        pre = max(0.0, t_fit - self.config.preshape_margin)
        cleared = self._clear(pos, rot, links, pre)
        return None if cleared is None else (*cleared, pre)

    def _approach_pose(self, rng, links) -> tuple[np.ndarray, np.ndarray] | None:
        a = _unit_sphere(rng)  # from the object toward the hand
        y = -a  # palm normal toward the object
        z = np.cross(y, _unit_sphere(rng))
        if np.linalg.norm(z) < 1e-6:
            return None
        z /= np.linalg.norm(z)
        rot = np.column_stack([np.cross(y, z), y, z])
        # the palm's front face centre travels toward the object's centre: a palm-first (power) approach
        face = self.model.palm_box_center + np.array([0.0, self.model.palm_half_extents[1], 0.0])
        aim = self.centre + rng.uniform(-self.config.offset_m, self.config.offset_m, 3)
        start = aim + a * (self.radius + self.config.approach_start_m) - rot @ face
        q = self.synergy.angles(0.0)
        def touching(qq, p, r):
            return self.contacts.touching(qq, p, r, links=links)

        if touching(q, start, rot):
            return None
        # advance along the palm normal until the first link is within tolerance (bisection)
        lo, hi = 0.0, self.radius * 2 + self.config.approach_start_m
        if not touching(q, start + y * hi, rot):
            return None  # passes the object without touching
        for _ in range(self.config.close_steps):
            mid = (lo + hi) / 2
            if not touching(q, start + y * mid, rot):
                lo = mid
            else:
                hi = mid
        return start + y * lo, rot, 0.0

    def _clear(self, pos, rot, links, pre: float = 0.0) -> tuple[np.ndarray, np.ndarray] | None:
        """Back the pre-shaped hand (closure ``pre``) off along its palm normal until none of
        ``links`` penetrates the mesh."""
        q = self.synergy.angles(pre)
        step, cfg = rot[:, 1] * self.config.retreat_step_m, self.config
        moved = 0.0
        while self.contacts.touching(q, pos, rot, penetrating=True, links=links):
            pos = pos - step
            moved += cfg.retreat_step_m
            if moved > cfg.max_retreat_m:
                return None
        return pos, rot

    # -- closing -----------------------------------------------------------------------------------
    def close(self, pos, rot, active=None, start: float = 0.0) -> np.ndarray:
        """Closure t (5,) per finger: the first t in [start, 1] where the finger touches (else 1).

        ``active`` (5,) bool: fingers that close (default all); the others get t = 0 here.
        ``start``: the pre-shape closure the search begins at.
        """
        active = np.ones(5, bool) if active is None else np.asarray(active, dtype=bool)
        cfg = self.config
        t_out = np.zeros(5)
        for f in range(5):
            if not active[f]:
                continue
            t_out[f] = 1.0
            q0, dq = self.synergy.q_open[f], self.synergy.delta[f]

            def touching(tf: float) -> bool:
                return self.contacts.finger_touching(f, q0 + tf * dq, pos, rot)

            if touching(start):
                t_out[f] = start
                continue
            prev = start
            hit = None
            n = max(1, int(math.ceil(cfg.close_steps * (1.0 - start))))
            for k in range(1, n + 1):
                tk = start + (1.0 - start) * k / n
                if touching(tk):
                    hit = tk
                    break
                prev = tk
            if hit is None:
                continue
            lo, hi = prev, hit
            for _ in range(cfg.bisect_steps):
                mid = (lo + hi) / 2
                if touching(mid):
                    hi = mid
                else:
                    lo = mid
            t_out[f] = hi
        return t_out


# -- other sources --------------------------------------------------------------------------------
def _pose_inverse(position, orientation) -> tuple[np.ndarray, np.ndarray]:
    r = quat_to_mat(orientation)
    return -r.T @ np.asarray(position, dtype=float), r.T


def candidates_from_recording(path, model: HandModel, object_name: str, object_position, object_orientation=(0, 0, 0, 1),
                              *, every: int = 1, side: str | None = None,
                              geometry: ObjectGeometry | None = None) -> list[GraspCandidate]:
    """Hand poses of a recording as candidates on an object placed in the recording's world.

    Parameters
    ----------
    path : a Leap recording (LeapJS playback, either layout) or the project's own format
    model : HandModel used to retarget joint positions to angles
    object_name : str
    object_position : (3,) m, object_orientation : (4,) xyzw
        Where the object is in the recording's (world, z-up) frame.
    every : use every n-th valid frame
    side : only hands of this side ("left" / "right")
    geometry : optional; when given, only hand poses with at least one finger contact are kept

    Returns
    -------
    list of GraspCandidate (object frame), ``source = "recording"``, ``note = "frame <id> hand <id>"``.
    """
    from ..leap.playback import read_recording

    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    rec = read_recording(path)
    inv_p, inv_r = _pose_inverse(object_position, object_orientation)
    contacts = HandMeshContacts(model, geometry) if geometry is not None else None
    out: list[GraspCandidate] = []
    for k, frame in enumerate(rec.frames):
        if k % every:
            continue
        for hand in frame.hands:
            if side is not None and hand.side != side:
                continue
            q = model.clamp(model.retarget(hand))
            pos = inv_r @ hand.palm_position + inv_p
            rot = inv_r @ hand.palm2world
            if contacts is not None and len(contacts.finger_contacts(q, pos, rot)) == 0:
                continue
            out.append(GraspCandidate(object_name, len(out), pos, rot, q, source="recording",
                                      note=f"frame {frame.frame_id} hand {hand.hand_id}"))
    return out


def save_candidates(path, candidates: Iterable[GraspCandidate], metadata: dict | None = None) -> None:
    """Write candidates as JSON lines (a header line, then one candidate per line)."""
    p = Path(path)
    with p.open("w", encoding="utf-8") as fh:
        fh.write(json.dumps({"format": CANDIDATE_FORMAT, "version": 1, "frame": "object",
                             "units": {"length": "m", "angle": "rad"}, "metadata": metadata or {}}) + "\n")
        for c in candidates:
            fh.write(json.dumps(c.to_dict()) + "\n")


def load_candidates(path) -> list[GraspCandidate]:
    """Read a file written by :func:`save_candidates` (``InputError`` naming the line when invalid)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    lines = p.read_text(encoding="utf-8").splitlines()
    if not lines:
        raise InputError(f"{p}: empty candidates file")
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError as e:
        raise InputError(f"{p}: line 1 is not JSON ({e.msg})") from None
    except (RecursionError, ValueError):
        raise InputError(f"{p}: line 1 is not a {CANDIDATE_FORMAT} header (nested too deeply, or a number too long)") from None
    if not isinstance(head, dict) or head.get("format") != CANDIDATE_FORMAT:
        raise InputError(f"{p}: not a {CANDIDATE_FORMAT} file (line 1 is {lines[0][:60]!r})")
    out = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            out.append(GraspCandidate.from_dict(json.loads(line)))
        except (json.JSONDecodeError, ValueError, TypeError) as e:
            raise InputError(f"{p}: line {n}: {e}") from None
        except RecursionError:
            raise InputError(f"{p}: line {n}: JSON nested too deeply") from None
    return out


__all__ = ["CandidateConfig", "CandidateGenerator", "ClosingSynergy", "GraspCandidate", "antipodal_pairs",
           "candidates_from_recording", "load_candidates", "object_seed", "sample_surface", "save_candidates"]
