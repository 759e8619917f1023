"""The grasp rules for many candidates × many settings at once (numpy broadcasting), for sweeps.

:func:`evaluate_settings` gives, candidate by candidate and setting by setting, the verdicts of
:func:`vgrasp.rules.evaluate` (tested): the same tie rules (:mod:`vgrasp.rules.ties`), the same
θ_crit of the friction mode. :func:`evaluate_configs` takes grasp configs instead of a grid and
resolves per-material θ, μ and θ mode as :func:`~vgrasp.rules.evaluate` does. The torque rule
(docs/rules.md, "The torque rule") is vectorised too: its axis (the widest opposed pair) and the
disturbance's torque about it are per candidate, its capacity per candidate × setting (μ, finger_force,
pad radius). The wrench LP is not vectorised, so a config with ``wrench = true`` is refused by name.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Any, Sequence

import numpy as np

from ..config import ANGLE_MODES, ANGLE_RANGE_DEG, PAIRINGS, SOFT_FINGER_FACTOR, GraspConfig, friction_angle_deg
from ..contacts import FingerContacts
from .scalar import MIN_AXIS_M, swung_torque
from .ties import angle_passes, no_disturbance, resists, spans_triangle

#: Candidate rows processed per block in :func:`evaluate_settings` (bounds memory to a few 10 MB).
SETTINGS_BLOCK_ELEMENTS = 2_000_000

_TRIPLES5 = tuple(combinations(range(5), 3))
_PAIRS5 = tuple(combinations(range(5), 2))
#: The torque rule's values of a setting with ``torque`` off (ignored there): the config defaults.
_DEFAULT_CONFIG = GraspConfig()


@dataclass(frozen=True, eq=False)
class CandidateBatch:
    """Per-candidate aggregated contacts padded to the 5 fingers (C candidates).

    mask : (C, 5) bool — finger in contact; points : (C, 5, 3) m; normals : (C, 5, 3) unit outward;
    forces : (C, 5) N, NaN = unknown (→ the setting's finger_force); disturbance : (C, 3) N, F_e;
    com : (C, 3) m, the object's centre of mass (the torque rule's moment centre), optional: a NaN row
    (or None for all) = the contacts' mean, as :func:`~vgrasp.rules.evaluate` without an object com.
    """

    mask: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    forces: np.ndarray
    disturbance: np.ndarray
    com: np.ndarray | None = None

    def __post_init__(self):
        m = np.asarray(self.mask, dtype=bool)
        c = m.shape[0] if m.ndim == 2 else -1
        com = np.full((max(c, 0), 3), np.nan) if self.com is None else self.com
        shapes = {"mask": (m, (c, 5)), "points": (self.points, (c, 5, 3)), "normals": (self.normals, (c, 5, 3)),
                  "forces": (self.forces, (c, 5)), "disturbance": (self.disturbance, (c, 3)), "com": (com, (c, 3))}
        for name, (a, shape) in shapes.items():
            a = np.asarray(a, dtype=bool if name == "mask" else float)
            if a.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return self.mask.shape[0]

    def subset(self, sel) -> "CandidateBatch":
        """The candidates ``sel`` (an index array or a boolean mask)."""
        return CandidateBatch(self.mask[sel], self.points[sel], self.normals[sel], self.forces[sel],
                              self.disturbance[sel], self.com[sel])

    @classmethod
    def from_finger_contacts(cls, cands: Sequence[FingerContacts], disturbance, com=None) -> "CandidateBatch":
        """Pad a list of aggregated contact sets; ``disturbance`` is (3,) for all or (C, 3); ``com``
        likewise, or None (the contacts' mean)."""
        c = len(cands)
        mask = np.zeros((c, 5), bool)
        pts = np.zeros((c, 5, 3))
        nrm = np.zeros((c, 5, 3))
        nrm[..., 2] = 1.0
        frc = np.full((c, 5), np.nan)
        for i, fc in enumerate(cands):
            mask[i, fc.fingers] = True
            pts[i, fc.fingers] = fc.points
            nrm[i, fc.fingers] = fc.normals
            frc[i, fc.fingers] = fc.forces
        dist = np.broadcast_to(np.asarray(disturbance, dtype=float), (c, 3)).copy()
        centre = None if com is None else np.broadcast_to(np.asarray(com, dtype=float), (c, 3)).copy()
        return cls(mask, pts, nrm, frc, dist, centre)


#: The Rule 2 mode names indexed by :func:`_mode_index` (``ANGLE_MODES`` is ("fixed", "friction", "coulomb")).
_MODE_NAMES = np.asarray(ANGLE_MODES)


def _mode_index(by_friction, widest_friction):
    """The index in ``ANGLE_MODES`` of a setting's mode from its two flags (scalars or arrays)."""
    return np.asarray(by_friction, dtype=int) + 2 * np.asarray(widest_friction, dtype=int)


@dataclass(frozen=True, eq=False)
class SettingsGrid:
    """S rule settings: angle_deg (S,), opposition (S,) bool (False = all-pairs), friction (S,),
    finger_force (S,), by_friction (S,) bool (True = ``angle_mode "friction"``: θ = θ_crit(friction),
    angle_deg then ignored; default all False), widest_friction (S,) bool (True = ``angle_mode
    "coulomb"``: the widest pair must also exceed θ_crit(friction); default all False), torque (S,)
    bool (the torque rule on; default all False), torque_pad_radius_m (S,) m and torque_swing_m (S,) m
    (``GraspConfig``'s; ignored where torque is off; default the config defaults)."""

    angle_deg: np.ndarray
    opposition: np.ndarray
    friction: np.ndarray
    finger_force: np.ndarray
    by_friction: np.ndarray | bool = False
    widest_friction: np.ndarray | bool = False
    torque: np.ndarray | bool = False
    torque_pad_radius_m: np.ndarray | float = _DEFAULT_CONFIG.torque_pad_radius_m
    torque_swing_m: np.ndarray | float = _DEFAULT_CONFIG.torque_swing_m

    def __post_init__(self):
        names = ("angle_deg", "opposition", "friction", "finger_force", "by_friction", "widest_friction", "torque",
                 "torque_pad_radius_m", "torque_swing_m")
        flags = ("opposition", "by_friction", "widest_friction", "torque")
        arrs = [np.atleast_1d(np.asarray(getattr(self, n), dtype=bool if n in flags else float)) for n in names]
        s = np.broadcast_shapes(*(a.shape for a in arrs))
        if len(s) != 1:
            raise ValueError(f"settings must be 1-D arrays, got shapes {[a.shape for a in arrs]}")
        for n, a in zip(names, arrs):
            object.__setattr__(self, n, np.broadcast_to(a, s).copy())
        lo, hi = ANGLE_RANGE_DEG
        if np.any(~np.isfinite(self.angle_deg) | (self.angle_deg <= lo) | (self.angle_deg >= hi)):
            raise ValueError(f"angle_deg must be in ({lo:g}, {hi:g}), got {self.angle_deg.tolist()[:10]}")
        if np.any(~np.isfinite(self.friction) | (self.friction < 0)):
            raise ValueError(f"friction must be >= 0, got {self.friction.tolist()[:10]}")
        if np.any(~np.isfinite(self.finger_force) | (self.finger_force <= 0)):
            raise ValueError(f"finger_force must be > 0, got {self.finger_force.tolist()[:10]}")
        if np.any(self.by_friction & self.widest_friction):
            raise ValueError("a setting is either angle_mode 'friction' (by_friction) or 'coulomb' (widest_friction)")
        if np.any(~np.isfinite(self.torque_pad_radius_m) | (self.torque_pad_radius_m <= 0)):
            raise ValueError(f"torque_pad_radius_m must be > 0 m, got {self.torque_pad_radius_m.tolist()[:10]}")
        if np.any(~np.isfinite(self.torque_swing_m) | (self.torque_swing_m < 0)):
            raise ValueError(f"torque_swing_m must be >= 0 m, got {self.torque_swing_m.tolist()[:10]}")

    def __len__(self) -> int:
        return len(self.angle_deg)

    @staticmethod
    def torque_variants(torques=(False,), pad_radii_m=None, swings_m=None) -> list[tuple[bool, float, float]]:
        """The (torque, pad radius, swing) of :meth:`product`: torque off once (its radius and swing are
        ignored: the config defaults), torque on once per radius × swing."""
        pad = (_DEFAULT_CONFIG.torque_pad_radius_m,) if pad_radii_m is None else tuple(map(float, pad_radii_m))
        swing = (_DEFAULT_CONFIG.torque_swing_m,) if swings_m is None else tuple(map(float, swings_m))
        if not len(torques):
            raise ValueError("torques must not be empty")
        for t in torques:
            if not isinstance(t, (bool, np.bool_)):
                raise ValueError(f"torque entries must be true or false, got {t!r:.40}")
        out = [(False, _DEFAULT_CONFIG.torque_pad_radius_m, _DEFAULT_CONFIG.torque_swing_m)] if not all(torques) else []
        if any(torques):
            out += [(True, a, w) for a in pad for w in swing]
        return out

    @classmethod
    def product(cls, angles_deg, pairings, frictions, finger_forces, angle_modes=("fixed",), torques=(False,),
                torque_pad_radii_m=None, torque_swings_m=None) -> "SettingsGrid":
        """The Cartesian product of the given values (pairing names ``all-pairs`` / ``opposition``,
        angle modes ``fixed`` / ``friction`` / ``coulomb``; the torque variants of
        :meth:`torque_variants` vary fastest, then the mode). A ``friction`` setting ignores its angle,
        so the friction-mode settings repeat once per angle; a torque-off setting ignores the pad radii
        and swings, so it is not repeated per radius and swing. The defaults give the grid without the
        torque rule."""
        for p in pairings:
            if p not in PAIRINGS:
                raise ValueError(f"pairing must be 'all-pairs' or 'opposition', got {p!r:.40}")
        for m in angle_modes:
            if m not in ANGLE_MODES:
                raise ValueError(f"angle_mode must be one of {list(ANGLE_MODES)}, got {m!r:.40}")
        tv = cls.torque_variants(tuple(torques), torque_pad_radii_m, torque_swings_m)
        g = np.meshgrid(np.asarray(angles_deg, float), np.asarray([p == "opposition" for p in pairings]),
                        np.asarray(frictions, float), np.asarray(finger_forces, float),
                        np.arange(len(angle_modes)), np.arange(len(tv)), indexing="ij")
        mode = np.asarray(list(angle_modes))[g[4].ravel()]
        t_on, t_pad, t_swing = (np.asarray(col)[g[5].ravel()] for col in zip(*tv)) if tv else ([], [], [])
        return cls(*(a.ravel() for a in g[:4]), mode == "friction", mode == "coulomb", t_on, t_pad, t_swing)

    @classmethod
    def from_configs(cls, configs: Sequence[GraspConfig], material: str | None = None,
                     object_friction: float | None = None) -> "SettingsGrid":
        """One setting per grasp config, resolved for ``material`` as :func:`~vgrasp.rules.evaluate`
        resolves it: the material's θ, μ and θ mode overrides, then the object's own μ when given;
        the torque rule's ``torque``, ``torque_pad_radius_m`` and ``torque_swing_m``.

        Raises ``ValueError`` naming ``wrench`` for a config with the wrench LP on: not vectorised.
        """
        configs = list(configs)
        if not configs:
            raise ValueError("from_configs needs at least one GraspConfig")
        rows = []
        for i, cfg in enumerate(configs):
            if cfg.wrench:
                raise ValueError(f"config {i}: wrench = true is not supported by the vectorised rules "
                                 "(the wrench LP runs per candidate: use vgrasp.rules.evaluate)")
            angle, mu = cfg.material_values(material)
            if object_friction is not None:
                mu = float(object_friction)
            mode = cfg.material_angle_mode(material)
            rows.append((angle, cfg.pairing == "opposition", mu, cfg.finger_force, mode == "friction",
                         mode == "coulomb", cfg.torque, cfg.torque_pad_radius_m, cfg.torque_swing_m))
        return cls(*(np.asarray(col) for col in zip(*rows)))

    def threshold_deg(self) -> np.ndarray:
        """(S,) the θ each setting compares with: angle_deg, or θ_crit(friction) where by_friction."""
        return np.where(self.by_friction, friction_angle_deg(self.friction), self.angle_deg)

    def angle_mode(self) -> np.ndarray:
        """(S,) each setting's Rule 2 mode name, ``"fixed"``, ``"friction"`` or ``"coulomb"``."""
        return _MODE_NAMES[_mode_index(self.by_friction, self.widest_friction)]

    def setting(self, i: int) -> dict[str, Any]:
        return {
            "angle_deg": float(self.angle_deg[i]),
            "pairing": "opposition" if self.opposition[i] else "all-pairs",
            "friction": float(self.friction[i]),
            "finger_force": float(self.finger_force[i]),
            "angle_mode": str(_MODE_NAMES[_mode_index(self.by_friction[i], self.widest_friction[i])]),
            "torque": bool(self.torque[i]),
            "torque_pad_radius_m": float(self.torque_pad_radius_m[i]),
            "torque_swing_m": float(self.torque_swing_m[i]),
        }


@dataclass(frozen=True, eq=False)
class SettingsVerdicts:
    """Verdicts of C candidates × S settings.

    rule1 : (C,) bool; rule2, anti_disturbance, grasped : (C, S) bool (False where an earlier rule
    failed); resist_n : (C, S) N, Σ r_i computed for every pair (also where not judged);
    disturbance_n : (C,) N, |F_e|; torque : (C, S) bool, the torque rule's verdict where judged (the
    setting has it on and anti-disturbance passed), False elsewhere; torque_nm : (C,) N·m, |τ| about
    the widest pair's axis (0 without an axis); torque_resist_nm : (C, S) N·m, the torque capacity
    where the setting has the rule on (also where not judged), 0 elsewhere.
    """

    rule1: np.ndarray
    rule2: np.ndarray
    anti_disturbance: np.ndarray
    grasped: np.ndarray
    resist_n: np.ndarray
    disturbance_n: np.ndarray
    torque: np.ndarray | None = None
    torque_nm: np.ndarray | None = None
    torque_resist_nm: np.ndarray | None = None


def _batch_rule1(b: CandidateBatch, collinear_area: float) -> np.ndarray:
    m = b.mask
    n = m.sum(axis=1)
    thumb = m[:, 0]
    area = np.zeros(len(b))
    for i, j, k in _TRIPLES5:
        u = b.points[:, j] - b.points[:, i]
        v = b.points[:, k] - b.points[:, i]
        a = 0.5 * np.linalg.norm(np.cross(u, v), axis=1)
        a = np.where(m[:, i] & m[:, j] & m[:, k], a, 0.0)
        np.maximum(area, a, out=area)
    return ((n >= 2) & thumb) | ((n >= 3) & spans_triangle(area, collinear_area))


def _batch_rule2_values(b: CandidateBatch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(all-pairs decisive angle (C,), opposition decisive angle (C,), widest pair angle (C,)) in degrees."""
    dots = np.einsum("cik,cjk->cij", b.normals, b.normals)
    ang = np.degrees(np.arccos(np.clip(dots, -1.0, 1.0)))
    pair = b.mask[:, :, None] & b.mask[:, None, :] & ~np.eye(5, dtype=bool)[None]
    all_pairs = np.where(pair, ang, np.inf).min(axis=(1, 2))
    best = np.where(pair, ang, -np.inf).max(axis=2)
    opp = np.where(b.mask, best, np.inf).min(axis=1)
    widest = np.where(b.mask, best, -np.inf).max(axis=1)
    return all_pairs, opp, widest


@dataclass(frozen=True, eq=False)
class _TorqueAxes:
    """The setting-independent part of the torque rule, per candidate: the widest pair's axis u, the
    centre of mass relative to its first contact r, the torque τ about u, and per finger |n_in·u|, the
    lever's normal component w·n_in (signed against τ) and its tangential length |w − (w·n_in) n_in|."""

    axis: np.ndarray  # (C,) bool: an axis exists (a pair, longer than MIN_AXIS_M)
    u: np.ndarray  # (C, 3)
    r: np.ndarray  # (C, 3)
    tau: np.ndarray  # (C,)
    nu: np.ndarray  # (C, 5)
    push: np.ndarray  # (C, 5) sign·(w·n_in), sign = −sign τ
    lever: np.ndarray  # (C, 5)


def _widest_pairs(b: CandidateBatch) -> tuple[np.ndarray, np.ndarray]:
    """(C,) finger codes of each candidate's widest pair (:func:`~vgrasp.rules.scalar.widest_pair`:
    the smallest dot, the first pair in combination order on ties), −1 below two fingers."""
    c = len(b)
    best = np.full(c, 2.0)
    ia = np.full(c, -1)
    ib = np.full(c, -1)
    n = b.normals
    for i, j in _PAIRS5:
        d = n[:, i, 0] * n[:, j, 0] + n[:, i, 1] * n[:, j, 1] + n[:, i, 2] * n[:, j, 2]
        take = b.mask[:, i] & b.mask[:, j] & (d < best)
        best = np.where(take, d, best)
        ia = np.where(take, i, ia)
        ib = np.where(take, j, ib)
    return ia, ib


def _torque_axes(b: CandidateBatch) -> _TorqueAxes:
    """The torque rule's per-candidate values, computed with the scalar rule's operations in its order
    (so both paths agree to the last bit on the same inputs)."""
    c = len(b)
    rows = np.arange(c)
    ia, ib = _widest_pairs(b)
    pair = ia >= 0
    pa = b.points[rows, np.where(pair, ia, 0)]
    pb = b.points[rows, np.where(pair, ib, 0)]
    ux, uy, uz = pb[:, 0] - pa[:, 0], pb[:, 1] - pa[:, 1], pb[:, 2] - pa[:, 2]
    ln = np.sqrt(ux * ux + uy * uy + uz * uz)
    axis = pair & (ln >= MIN_AXIS_M)
    safe = np.where(axis, ln, 1.0)
    ux, uy, uz = ux / safe, uy / safe, uz / safe
    # the moments' centre: the object's com, else the contacts' mean (summed in finger order, as np.mean)
    total = np.zeros((c, 3))
    for k in range(5):
        total = total + np.where(b.mask[:, k, None], b.points[:, k], 0.0)
    mean = total / np.maximum(b.mask.sum(axis=1), 1)[:, None]
    com = np.where(np.isnan(b.com).any(axis=1)[:, None], mean, b.com)
    rx, ry, rz = com[:, 0] - pa[:, 0], com[:, 1] - pa[:, 1], com[:, 2] - pa[:, 2]
    fx, fy, fz = b.disturbance[:, 0], b.disturbance[:, 1], b.disturbance[:, 2]
    tau = ux * (ry * fz - rz * fy) + uy * (rz * fx - rx * fz) + uz * (rx * fy - ry * fx)
    sign = np.where(tau > 0, -1.0, 1.0)[:, None]
    ux_, uy_, uz_ = ux[:, None], uy[:, None], uz[:, None]
    nx, ny, nz = -b.normals[..., 0], -b.normals[..., 1], -b.normals[..., 2]  # inward
    nu = np.abs(nx * ux_ + ny * uy_ + nz * uz_)
    qx, qy, qz = (b.points[..., 0] - pa[:, 0, None], b.points[..., 1] - pa[:, 1, None],
                  b.points[..., 2] - pa[:, 2, None])
    wx, wy, wz = uy_ * qz - uz_ * qy, uz_ * qx - ux_ * qz, ux_ * qy - uy_ * qx
    wn = wx * nx + wy * ny + wz * nz
    tx, ty, tz = wx - wn * nx, wy - wn * ny, wz - wn * nz
    lever = np.sqrt(tx * tx + ty * ty + tz * tz)
    return _TorqueAxes(axis, np.stack([ux, uy, uz], axis=1), np.stack([rx, ry, rz], axis=1),
                       np.where(axis, tau, 0.0), nu, sign * wn, lever)


def _batch_torque(b: CandidateBatch, settings: SettingsGrid, on: np.ndarray,
                  judged: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The torque rule on the settings ``on`` (indices, T): (verdict (C, T) bool, capacity (C, T) N·m,
    |τ| (C,) N·m). The capacity sums, finger by finger in the scalar rule's order, γ·f·|n·u| and
    max(0, f·(s·(w·n) + μ·|w_t|)), f the known force or the setting's finger_force; the swing
    (:func:`~vgrasp.rules.scalar.swung_torque`) is judged where the pose's torque is not resisted and
    ``judged`` (C, T) says the verdict counts (it costs one scalar call per candidate and swing)."""
    ax = _torque_axes(b)
    c, t = len(b), len(on)
    mu = settings.friction[on]
    ff = settings.finger_force[on]
    gamma = SOFT_FINGER_FACTOR * mu * settings.torque_pad_radius_m[on]  # (T,)
    unknown = np.isnan(b.forces)
    cap = np.empty((c, t))
    block = max(1, SETTINGS_BLOCK_ELEMENTS // max(1, 5 * t))
    for lo in range(0, c, block):
        hi = min(c, lo + block)
        total = np.zeros((hi - lo, t))
        for k in range(5):
            m = b.mask[lo:hi, k, None]
            f = np.where(unknown[lo:hi, k, None], ff[None, :], b.forces[lo:hi, k, None])  # (b, T)
            total = total + np.where(m, gamma[None, :] * f * ax.nu[lo:hi, k, None], 0.0)
            r = f * (ax.push[lo:hi, k, None] + mu[None, :] * ax.lever[lo:hi, k, None])
            total = total + np.where(m & (r > 0.0), r, 0.0)
        cap[lo:hi] = total
    cap[~ax.axis] = 0.0  # no axis: nothing to judge (as the scalar rule records it)
    tau = np.abs(ax.tau)
    passed = ~ax.axis[:, None] | resists(cap, tau[:, None])
    swing = settings.torque_swing_m[on]
    retry = ~passed & judged & (swing[None, :] > 0)
    for w in np.unique(swing[retry.any(axis=0)]):
        cols = np.nonzero(swing == w)[0]
        for i in np.nonzero(retry[:, cols].any(axis=1))[0]:
            swung = float(swung_torque(tuple(ax.u[i].tolist()), tuple(ax.r[i].tolist()),
                                       tuple(b.disturbance[i].tolist()), float(w)))
            passed[i, cols] |= resists(cap[i, cols], swung)
    return passed, cap, tau


def evaluate_settings(
    batch: CandidateBatch, settings: SettingsGrid, collinear_area: float = 1e-5
) -> SettingsVerdicts:
    """Verdicts for every candidate × setting at once (numpy broadcasting).

    Parameters
    ----------
    batch : CandidateBatch (C candidates)
    settings : SettingsGrid (S settings of θ or the friction mode, pairing, μ, finger_force)
    collinear_area : m², Rule 1 (shared by all settings)

    Returns
    -------
    SettingsVerdicts
        Equal, candidate by candidate and setting by setting, to :func:`evaluate` with the same
        values (tested), the torque rule included (per candidate the batch's ``com``, else the
        contacts' mean). The wrench LP is not vectorised.
    """
    c, s = len(batch), len(settings)
    r1 = _batch_rule1(batch, collinear_area)
    ap, opp, widest = _batch_rule2_values(batch)
    dec = np.where(settings.opposition[None, :], opp[:, None], ap[:, None])
    r2 = r1[:, None] & angle_passes(dec, settings.threshold_deg()[None, :])
    if settings.widest_friction.any():
        wide = angle_passes(widest[:, None], friction_angle_deg(settings.friction)[None, :])
        r2 &= ~settings.widest_friction[None, :] | wide

    fe = np.linalg.norm(batch.disturbance, axis=1)  # (C,)
    zero = no_disturbance(fe)
    safe = np.where(zero, 1.0, fe)
    cos = np.einsum("cik,ck->ci", batch.normals, batch.disturbance) / safe[:, None]
    sin = np.linalg.norm(np.cross(batch.normals, batch.disturbance[:, None, :]), axis=2) / safe[:, None]
    unknown = np.isnan(batch.forces) & batch.mask
    fk = np.where(batch.mask & ~unknown, batch.forces, 0.0)  # known forces (0 elsewhere)
    fu = unknown.astype(float)  # 1 where the setting's finger_force applies
    resist = np.empty((c, s))
    block = max(1, SETTINGS_BLOCK_ELEMENTS // max(1, 5 * s))
    mu = settings.friction[None, :, None]
    for lo in range(0, c, block):
        hi = min(c, lo + block)
        a = np.maximum(cos[lo:hi, None, :] + mu * sin[lo:hi, None, :], 0.0)  # (b, S, 5)
        resist[lo:hi] = np.einsum("csi,ci->cs", a, fk[lo:hi]) + settings.finger_force[None, :] * np.einsum(
            "csi,ci->cs", a, fu[lo:hi]
        )
    resist[zero] = 0.0
    anti = r2 & (resists(resist, fe[:, None]) | zero[:, None])
    grasped = anti.copy()
    torque = np.zeros((c, s), bool)
    torque_resist = np.zeros((c, s))
    torque_nm = np.zeros(c)
    on = np.nonzero(settings.torque)[0]
    if len(on):
        passed, torque_resist[:, on], torque_nm = _batch_torque(batch, settings, on, anti[:, on])
        torque[:, on] = passed & anti[:, on]
        grasped[:, on] = torque[:, on]
    return SettingsVerdicts(r1, r2, anti, grasped, resist, fe, torque, torque_nm, torque_resist)


def evaluate_configs(batch: CandidateBatch, configs: Sequence[GraspConfig], material: str | None = None,
                     object_friction: float | None = None) -> SettingsVerdicts:
    """:func:`evaluate_settings` with one setting per grasp config (:meth:`SettingsGrid.from_configs`:
    materials resolved, the torque rule included, ``wrench = true`` refused by name); the configs must
    share ``collinear_area`` (Rule 1 is judged once per candidate)."""
    configs = list(configs)
    areas = {cfg.collinear_area for cfg in configs}
    if len(areas) > 1:
        raise ValueError(f"configs must share one collinear_area for the vectorised rules, got {sorted(areas)}")
    grid = SettingsGrid.from_configs(configs, material, object_friction)
    return evaluate_settings(batch, grid, areas.pop())
