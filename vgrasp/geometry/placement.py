"""Pads placed on surface points: inverse kinematics of the palm pose and two fingers' closed poses.

A *placed* grasp starts from two sampled surface points with nearly opposite normals (an antipodal
pair, :func:`~vgrasp.geometry.candidates.antipodal_pairs`): the thumb's pad goes on one, a long
finger's pad on the other. :func:`place_pads` solves for the palm pose (6 numbers) and both fingers'
joint angles (4 each, inside the model's limits) so that each pad touches its point with its surface
normal — a bounded nonlinear least-squares problem (``scipy.optimize.least_squares``, trust-region
reflective), warm-started from the thumb–index pinch of the closing synergy. No physics here.

The pad of a finger (:func:`pad_frame`) is a point on the side of its distal capsule: the point at
fraction ``s`` of the distal bone (a free variable in :data:`PAD_S_RANGE`) pushed out by the radius
along the direction the finger flexes (the palmar side), rotated about the bone by a free angle
``ψ`` within :data:`PAD_ROLL_RAD` (pads are round): the pad of :mod:`vgrasp.hand.pads` (the one
definition; :func:`vgrasp.hand.pads.pad_points` with :meth:`~vgrasp.hand.pads.PadConfig.placed`
gives the same point and direction, tested), whose ``s`` and ψ the :class:`Placement` returns. A pad touches a point ``p`` with outward normal
``n`` when that capsule surface point is at ``p`` and its outward direction is ``−n``:

* position residual ``(c + r·m − p) / PAD_POSITION_SCALE_M`` (c = axis point, m = the pad's direction),
* normal residual ``(m + n) / PAD_NORMAL_SCALE`` (three components; zero when the pad faces the
  surface head-on, which also makes the bone tangent to it).

The solution is only a proposal: :class:`~vgrasp.geometry.candidates.CandidateGenerator` checks
it with the exact fcl geometry (no link deeper than 1 mm, both pads within 1 mm of the surface) and
discards it otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..hand.model import HandModel
from ..hand.pads import PAD_ROLL_RAD, PAD_S_RANGE
#: Residual scales: 1 mm of pad position weighs as much as 0.02 (≈ 1.1°) of pad direction.
PAD_POSITION_SCALE_M = 1e-3
PAD_NORMAL_SCALE = 0.02
#: Joint angles stay this far inside the limits (rad): the physics hand's motors are not asked to
#: hold a pose exactly at a limit.
LIMIT_MARGIN_RAD = math.radians(2.0)
#: The solve counts as converged when every pad is within this distance of its point (m) and
#: faces it within :data:`SOLVED_ANGLE_DEG`; the exact check follows in fcl.
SOLVED_POSITION_M = 5e-4
SOLVED_ANGLE_DEG = 5.0
#: Iterations (residual evaluations) allowed in one solve; the Jacobian is one batched evaluation.
MAX_NFEV = 60
#: Relative tolerances of the solve (cost, step, gradient): residuals are in mm and ~1° units, so
#: 1e-4 stops well inside :data:`SOLVED_POSITION_M` / :data:`SOLVED_ANGLE_DEG`.
SOLVE_TOL = 1e-4
#: How far the distal capsule may reach into the (approximate) surface before the solve pushes it
#: off: half the 1 mm the exact check allows.
DISTAL_SLACK_M = 5e-4
#: Palm rolls about the pad line tried as starting points (the best one starts the solve).
ROLL_STARTS = 12
#: Solves tried per placement, from the best palm-roll starts in order, until one converges (2:
#: solved placements +20–40 % on the box and the gun, measured over 50 pairs each; a third adds
#: less than the second at the same cost).
SOLVE_STARTS = 2
#: Finite-difference step of the Jacobian (rad, or fraction of the distal bone for ``s``).
FD_STEP = 1e-6
#: Clearance the solve keeps between the object and the palm and the non-distal bones (m), beyond
#: their radius: more than the 1 mm contact tolerance, so that only the pads touch.
CLEARANCE_M = 2e-3


def _rotvec(v) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    v = np.asarray(v, dtype=float)
    th = float(np.linalg.norm(v))
    if th < 1e-12:
        return np.eye(3)
    k = v / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * (kx @ kx)


def _min_rotation(a, b) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto unit vector ``b`` (not antiparallel)."""
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    kx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + kx + (kx @ kx) / (1.0 + c)


class _Finger:
    """Plain-float kinematics of one finger's pad (the inner loop of the solve)."""

    def __init__(self, model: HandModel, finger: int):
        f = model.fingers[finger]
        self.l1, self.l2, self.l3 = (float(x) for x in f.lengths)
        self.r = float(f.radius)
        self.rr = f.root_rotation.tolist()
        self.root = f.root_position.tolist()

    def pad(self, a, f1, f2, f3, s, psi) -> tuple[tuple, tuple]:
        """(pad point, outward pad direction) in the palm frame (see :func:`pad_frame`)."""
        sa, ca = math.sin(a), math.cos(a)
        p1, p2 = f1, f1 + f2
        p3 = p2 + f3
        c1, s1, c2, s2, c3, s3 = math.cos(p1), math.sin(p1), math.cos(p2), math.sin(p2), math.cos(p3), math.sin(p3)
        # bone directions in the root frame: (sa cφ, −sφ, ca cφ)
        ux, uy, uz = sa * c3, -s3, ca * c3
        k = s * self.l3
        cx = sa * (self.l1 * c1 + self.l2 * c2) + k * ux
        cy = -(self.l1 * s1 + self.l2 * s2) + k * uy
        cz = ca * (self.l1 * c1 + self.l2 * c2) + k * uz
        m0x, m0y, m0z = -sa * s3, -c3, -ca * s3  # d u / d φ3: the palmar side
        # side = u × m0
        sx, sy, sz = uy * m0z - uz * m0y, uz * m0x - ux * m0z, ux * m0y - uy * m0x
        cp, sp = math.cos(psi), math.sin(psi)
        mx, my, mz = cp * m0x + sp * sx, cp * m0y + sp * sy, cp * m0z + sp * sz
        r = self.r
        qx, qy, qz = cx + r * mx, cy + r * my, cz + r * mz
        (a0, a1, a2), (b0, b1, b2), (d0, d1, d2) = self.rr
        o = self.root
        pt = (a0 * qx + a1 * qy + a2 * qz + o[0], b0 * qx + b1 * qy + b2 * qz + o[1], d0 * qx + d1 * qy + d2 * qz + o[2])
        mm = (a0 * mx + a1 * my + a2 * mz, b0 * mx + b1 * my + b2 * mz, d0 * mx + d1 * my + d2 * mz)
        return pt, mm


def pad_frame(model: HandModel, finger: int, q, s: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """(pad surface point (3,), outward pad direction (3,)) in the palm frame of ``finger`` at joint
    angles ``q`` (4,), pad position ``s`` along the distal bone and roll ``psi`` (rad)."""
    pt, mm = _Finger(model, finger).pad(*(float(x) for x in q), float(s), float(psi))
    return np.array(pt), np.array(mm)


@dataclass(frozen=True)
class Placement:
    """A solved placement: palm pose (object frame), the two fingers' angles, residual errors, and
    where their pads are: ``pad_s`` (2,) along the distal bones and ``pad_roll`` (2,) rad
    (:mod:`vgrasp.hand.pads`)."""

    palm_position: np.ndarray
    palm2world: np.ndarray
    fingers: tuple[int, int]
    angles: np.ndarray  # (2, 4) rad
    position_error_m: float
    angle_error_deg: float
    pad_s: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    pad_roll: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))

    @property
    def solved(self) -> bool:
        return self.position_error_m <= SOLVED_POSITION_M and self.angle_error_deg <= SOLVED_ANGLE_DEG


class _Batch:
    """Batched (numpy) kinematics of the thumb and its partner: pads, bone segments and the palm
    pose for N parameter rows at once, so a finite-difference Jacobian is one evaluation."""

    def __init__(self, model: HandModel, fingers: tuple[int, int]):
        self.model = model
        self.fingers = fingers
        fg = [model.fingers[f] for f in fingers]
        self.lengths = np.stack([f.lengths for f in fg])  # (2, 3)
        self.radius = np.array([f.radius for f in fg])
        self.rr = np.stack([f.root_rotation for f in fg])  # (2, 3, 3)
        self.root = np.stack([f.root_position for f in fg])  # (2, 3)

    def chains(self, x: np.ndarray):
        """x (N, 13) -> joints (N, 2, 4, 3) palm frame, pad points (N, 2, 3), pad directions (N, 2, 3)."""
        n = len(x)
        q = x[:, :8].reshape(n, 2, 4)
        s, psi = x[:, 8:10], x[:, 10:12]
        a = q[..., 0]
        phi = np.cumsum(q[..., 1:], axis=2)  # (N, 2, 3)
        sa, ca = np.sin(a)[..., None], np.cos(a)[..., None]
        cp, sp = np.cos(phi), np.sin(phi)
        d = np.stack([sa * cp, -sp, ca * cp], axis=-1)  # (N, 2, 3 bones, 3) root frame
        bones = d * self.lengths[None, :, :, None]
        pts = np.concatenate([np.zeros((n, 2, 1, 3)), np.cumsum(bones, axis=2)], axis=2)  # (N, 2, 4, 3)
        u = d[:, :, 2]
        s3, c3 = sp[..., 2], cp[..., 2]
        m0 = np.stack([-sa[..., 0] * s3, -c3, -ca[..., 0] * s3], axis=-1)
        side = np.cross(u, m0)
        m = np.cos(psi)[..., None] * m0 + np.sin(psi)[..., None] * side
        c = pts[:, :, 2] + (s * self.lengths[None, :, 2])[..., None] * u
        pad = c + self.radius[None, :, None] * m
        to_palm = lambda v: np.einsum("fij,nfj->nfi", self.rr, v)  # noqa: E731
        joints = np.einsum("fij,nfkj->nfki", self.rr, pts) + self.root[None, :, None, :]
        return joints, to_palm(pad) + self.root[None], to_palm(m)

    @staticmethod
    def pose(pad: np.ndarray, targets: np.ndarray, roll: np.ndarray):
        """Palm rotations (N, 3, 3) and positions (N, 3): pads' line onto the targets' line, the
        thumb's pad on its target, turned by ``roll`` (N,) about the line."""
        e = pad[:, 1] - pad[:, 0]
        e = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
        u = targets[1] - targets[0]
        u = u / np.linalg.norm(u)
        v = np.cross(e, u[None, :])
        c = e @ u
        k = np.zeros((len(e), 3, 3))
        k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
        k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
        align = np.eye(3)[None] + k + (k @ k) / np.maximum(1.0 + c, 1e-9)[:, None, None]
        ux = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
        sr, cr = np.sin(roll)[:, None, None], np.cos(roll)[:, None, None]
        turn = np.eye(3)[None] + sr * ux[None] + (1 - cr) * (ux @ ux)[None]
        rot = turn @ align
        pos = targets[0][None] - np.einsum("nij,nj->ni", rot, pad[:, 0])
        return rot, pos


class SurfaceSDF:
    """An approximate signed distance to the object's surface from oriented surface samples: the
    largest distance of a point to the tangent planes of its :data:`SDF_NEIGHBOURS` nearest
    samples, ``max_k n_k · (x − p_k)`` (negative inside). Exact over a flat face, within
    ~(spacing)² / (2 R) on a surface of curvature radius R; the maximum keeps a point beyond a
    convex edge outside (one of its neighbours lies on the other face).
    Used only to steer the solve away from the object; the exact check is fcl's."""

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        from scipy.spatial import cKDTree

        self.points = np.asarray(points, dtype=float)
        self.normals = np.asarray(normals, dtype=float)
        self.tree = cKDTree(self.points)

    def neighbours(self, x: np.ndarray) -> np.ndarray:
        """Indices (..., k) of the nearest samples of points ``x`` (..., 3)."""
        _, k = self.tree.query(x.reshape(-1, 3), k=SDF_NEIGHBOURS)
        return k.reshape(x.shape[:-1] + (SDF_NEIGHBOURS,))

    def __call__(self, x: np.ndarray, neighbours: np.ndarray | None = None) -> np.ndarray:
        """Signed distances (...) of points ``x`` (..., 3); ``neighbours`` (broadcastable to
        (..., k)) reuses the sample choice of nearby points (a finite-difference Jacobian's)."""
        k = self.neighbours(x) if neighbours is None else np.broadcast_to(neighbours, x.shape[:-1] + (SDF_NEIGHBOURS,))
        d = np.einsum("...kj,...kj->...k", x[..., None, :] - self.points[k], self.normals[k])
        return d.max(axis=-1)


#: Nearest samples whose tangent planes :class:`SurfaceSDF` consults.
SDF_NEIGHBOURS = 4
#: Points per bone at which the solve measures the clearance, and the palm box's sample grid per
#: axis (its surface points on a 3 × 3 × 3 grid).
BONE_SAMPLES = 5
_T = np.linspace(0.0, 1.0, BONE_SAMPLES)
#: Points per bone at which the other fingers' clearance is measured (``rest`` of :func:`place_pads`).
_T_REST = np.linspace(0.0, 1.0, 3)
_BOX = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)],
                dtype=float)


def rest_fingers(fingers) -> list[int]:
    """The fingers other than ``fingers``, in order: the rows of :func:`place_pads`'s ``rest``."""
    return [f for f in range(5) if f not in tuple(fingers)]


def place_pads(model: HandModel, fingers: tuple[int, int], targets: np.ndarray, normals: np.ndarray,
               roll: float, q0: np.ndarray, sdf: SurfaceSDF | None = None,
               rest: np.ndarray | None = None) -> Placement:
    """Solve the joint angles of ``fingers`` (two finger codes: the thumb and its partner) and the
    palm pose so that each one's pad touches its target point (``targets`` (2, 3), outward
    ``normals`` (2, 3), object frame).

    The palm pose is not a free variable: it is the rigid motion that puts the two pads on the
    two targets (:meth:`_Batch.pose`) with a roll angle about their line, which is. So the solve
    has the pads' aperture to fit (one residual) and both pad directions to align (six), over 8
    joint angles, 2 pad positions, 2 pad rolls and the palm roll; ``roll`` and ``q0`` (2, 4) start
    it. ``sdf``: the object's approximate signed distance; the palm box and both fingers' capsules
    are pushed off the object with it (one residual per bone and one for the palm, the deepest
    intrusion in mm with :data:`CLEARANCE_M` to spare) — a soft stand-in for the exact fcl check
    done afterwards. ``rest`` (P, F, 4, 3): joint points (palm frame) of the F other fingers in P
    alternative poses (e.g. open and curled); each of them is pushed off the object in whichever
    of its poses intrudes least (one residual per finger), so the hand has somewhere to put it —
    without it a finger beside the pinch on a large face is inside the object in every pose.
    """
    from scipy.optimize import least_squares

    targets = np.asarray(targets, dtype=float)
    normals = np.asarray(normals, dtype=float)
    width = float(np.linalg.norm(targets[1] - targets[0]))
    batch = _Batch(model, tuple(fingers))
    lim = model.limits
    lo_q = np.concatenate([lim[f, :, 0] + LIMIT_MARGIN_RAD for f in fingers])
    hi_q = np.concatenate([lim[f, :, 1] - LIMIT_MARGIN_RAD for f in fingers])
    x0_q = np.clip(np.asarray(q0, dtype=float).reshape(-1), lo_q, hi_q)
    s_mid = 0.5 * (PAD_S_RANGE[0] + PAD_S_RANGE[1])
    # x = q (8), s (2), ψ (2), palm roll (1)
    x0 = np.concatenate([x0_q, [s_mid, s_mid, 0.0, 0.0, float(roll)]])
    lo = np.concatenate([lo_q, [PAD_S_RANGE[0]] * 2, [-PAD_ROLL_RAD] * 2, [-1e3]])
    hi = np.concatenate([hi_q, [PAD_S_RANGE[1]] * 2, [PAD_ROLL_RAD] * 2, [1e3]])
    # the proximal capsule keeps CLEARANCE_M off; the middle one too at its proximal end, tapering to
    # none at the joint it shares with the distal bone (that joint is one radius off a flat face the
    # pad lies on: a constant clearance there cannot be met); the distal one touches at its pad (and
    # may dip DISTAL_SLACK_M into a curved surface beyond it)
    margin = np.stack([np.full(BONE_SAMPLES, CLEARANCE_M), CLEARANCE_M * (1.0 - _T),
                       np.full(BONE_SAMPLES, -DISTAL_SLACK_M)])  # (3 bones, T)
    radii = batch.radius[:, None, None] + margin[None]  # (2, 3, T)
    hc = np.asarray(model.palm_box_center)
    if rest is not None:
        rest = np.asarray(rest, dtype=float)
        ra, rb = rest[:, :, :3], rest[:, :, 1:]
        rest_pts = (ra[..., None, :] + _T_REST[:, None] * (rb - ra)[..., None, :]).reshape(-1, 3)
        rest_shape = rest.shape[:2] + (3 * len(_T_REST),)  # (P, F, bones × samples)
        rest_r = np.array([model.fingers[f].radius for f in rest_fingers(fingers)])[:rest.shape[1]] + CLEARANCE_M

    def residuals(x: np.ndarray, reuse: bool = False) -> np.ndarray:  # (N, 13) -> (N, 14)
        """Residual rows of parameter rows ``x``; ``reuse``: the SDF samples of row 0 serve all rows."""
        joints, pad, m = batch.chains(x)
        rot, pos = batch.pose(pad, targets, x[:, 12])
        mw = np.einsum("nij,nfj->nfi", rot, m)
        ap = np.linalg.norm(pad[:, 1] - pad[:, 0], axis=1)
        cols = [((ap - width) / PAD_POSITION_SCALE_M)[:, None],
                ((mw + normals[None]) / PAD_NORMAL_SCALE).reshape(len(x), 6)]
        if sdf is not None:
            n = len(x)
            jw = np.einsum("nij,nfkj->nfki", rot, joints) + pos[:, None, None]  # (N, 2, 4, 3)
            a, b = jw[:, :, :3], jw[:, :, 1:]
            pts = a[..., None, :] + _T[:, None] * (b - a)[..., None, :]  # (N, 2, 3 bones, T, 3)
            box = np.einsum("nij,pj->npi", rot, _BOX * model.palm_half_extents + hc) + pos[:, None]
            parts = [pts.reshape(n, -1, 3), box]
            if rest is not None:
                parts.append(np.einsum("nij,pj->npi", rot, rest_pts) + pos[:, None])
            allp = np.concatenate(parts, axis=1)
            sd = sdf(allp, sdf.neighbours(allp[:1]) if reuse else None)
            nb = pts.shape[1] * pts.shape[2] * pts.shape[3]
            depth = radii[None] - sd[:, :nb].reshape(pts.shape[:-1])
            cols.append(np.maximum(0.0, depth.max(axis=3)).reshape(n, 6) / PAD_POSITION_SCALE_M)
            cols.append((np.maximum(0.0, CLEARANCE_M - sd[:, nb:nb + len(_BOX)]).max(axis=1)
                         / PAD_POSITION_SCALE_M)[:, None])
            if rest is not None:
                rd = rest_r[None, None, :, None] - sd[:, nb + len(_BOX):].reshape((n,) + rest_shape)
                cols.append(np.maximum(0.0, rd.max(axis=3)).min(axis=1) / PAD_POSITION_SCALE_M)
        return np.concatenate(cols, axis=1)

    def fun(x):
        return residuals(x[None])[0]

    def jac(x):
        h = np.full(len(x), FD_STEP)
        h = np.where(x + h > hi, -h, h)
        xs = np.vstack([x[None], x[None] + np.diag(h)])
        r = residuals(xs, reuse=True)
        return ((r[1:] - r[0]) / h[:, None]).T

    # start from the best of ROLL_STARTS palm rolls (one batched evaluation)
    starts = np.repeat(x0[None], ROLL_STARTS, axis=0)
    starts[:, 12] = float(roll) + 2 * np.pi * np.arange(ROLL_STARTS) / ROLL_STARTS
    order = np.argsort((residuals(starts) ** 2).sum(axis=1))
    for x0 in starts[order[:SOLVE_STARTS]]:
        res = least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", max_nfev=MAX_NFEV, ftol=SOLVE_TOL,
                            xtol=SOLVE_TOL, gtol=SOLVE_TOL)
        x = res.x
        joints, pad, m = batch.chains(x[None])
        rot, pos = batch.pose(pad, targets, x[None, 12])
        rot, pos = rot[0], pos[0]
        perr = abs(float(np.linalg.norm(pad[0, 1] - pad[0, 0])) - width)
        cosang = -np.einsum("ij,fj,fi->f", rot, m[0], normals)
        aerr = float(np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0))).max())
        u, _, vt = np.linalg.svd(rot)
        sol = Placement(pos, u @ vt, tuple(fingers), x[:8].reshape(2, 4).copy(), perr, aerr, x[8:10].copy(),
                        x[10:12].copy())
        if sol.solved:
            break
    return sol


__all__ = ["PAD_ROLL_RAD", "PAD_S_RANGE", "Placement", "SurfaceSDF", "pad_frame", "place_pads", "rest_fingers"]
