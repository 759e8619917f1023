"""Physics ground truth of a grasp candidate: does the object really stay in a friction-only hand?

The squeeze (``TruthProtocol.squeeze``) is by default the pad squeeze: the hand rigid at the
candidate's angles, every fingertip that touches the object pressing a commanded force through a
force-controlled pad: where synthesis placed it (the candidate's ``pads``), else where it touches
(:meth:`TruthWorld._pad_scene`, docs/physics_truth.md). With
``squeeze = "motors"`` the fingers' bounded position motors squeeze instead (steps 1–2 below).

The protocol (:class:`TruthProtocol`, every number in it is a sweep-config parameter):

1. **Place** — the object (its material's restitution, friction μ as given) is held at
   :data:`OBJECT_POSITION` by a fixed constraint (the *support*); the physics hand
   (:class:`~vgrasp.sim.hand_body.HandBody`: palm on a bounded-force constraint, fingers on bounded
   motors, no attachment of any kind, friction 1.0 so the pair coefficient is the object's μ) is
   reset to the candidate's pose with its contact angles.
2. **Close** — the finger targets are driven a little past contact (``overshoot`` along each
   finger's closing synergy) for ``close_s``; each joint motor's torque is bounded by
   ``finger_torque_nm``, so the squeeze force is bounded.
3. **Release** — the support constraint is removed. The object's pose relative to the palm at this
   instant is the reference.
4. **Hold** — gravity only, for ``hold_s``.
5. **Shake** — for each axis in ``axes`` (world x, y, z) the *palm target* moves by
   ``D (1 − cos ωt)`` along the axis for one period (ω = 2π ``shake_hz``, D = a / ω²): the hand's
   acceleration is ``a cos ωt``, i.e. +a, −a and +a again along the axis (so ±x, ±y, ±z), peak
   ``shake_accel`` m/s². The motion is applied by moving the hand's target, never by forces on the
   object.

**Success** (``stable``) = at every step after the release the object's origin stays within
``tolerance_m`` of its reference position in the palm frame and its orientation within
``rotation_limit_deg`` of the reference. ``dropped``: after a failure the hand is held still for
``drop_check_s``; the object is dropped if it is then more than ``drop_distance_m`` from its
reference. The run stops at the first failing step (the outcome is then
known), which makes unstable candidates cheap.

One :class:`TruthWorld` per worker process holds one DIRECT :class:`~vgrasp.sim.Sim` (one client,
reused); each candidate runs in a world rebuilt with ``resetSimulation`` on it, so its outcome does
not depend on what ran before it in the same process (tested; ``reuse_state=True`` trades that for
``saveState``/``restoreState``, see :class:`TruthWorld`).
PyBullet is only called through ``sim.client``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pybullet

from ..config import PAD_CONTACT_RADIUS_M, PAD_TORSIONS, SOFT_FINGER_FACTOR
from ..configio import Config, check_number, choice, custom, integer, number
from ..contacts import contacts_from_pybullet
from ..hand.model import HandModel
from ..hand.pads import PadConfig, distal_frames
from ..hand.urdf import capsule_segment
from ..objects.body import ObjectBody, load_object
from ..objects.spec import ObjectSpec
from ..sim.hand_body import HandBody, HandBodyConfig
from ..sim.squeeze import MAX_SQUEEZE_N, PadSqueeze
from ..sim.world import Sim, SimConfig
from ..units import FINGERS, GRAVITY, mat_to_quat, quat_angle_deg

#: The soft-finger pad (``TruthProtocol.pad_torsion = "soft"``): a contact of normal force N on a
#: patch of radius a (:data:`~vgrasp.config.PAD_CONTACT_RADIUS_M`) resists up to (2/3)·μ·N·a about
#: its normal (:data:`~vgrasp.config.SOFT_FINGER_FACTOR`). The pad links get spinning friction (2/3)·a; PyBullet's pair coefficient is spinning_pad·μ_object
#: + spinning_object·μ_hand with the object's spinning friction 0 (docs/pybullet.md), i.e. exactly
#: (2/3)·a·μ — measured with ``vgrasp friction-check --test torsion``: bisected γ / theory 0.993–1.000.
PAD_SPINNING_M = SOFT_FINGER_FACTOR * PAD_CONTACT_RADIUS_M
#: Force bound of the support constraint (N): far above any squeeze (5 fingers × ~10 N), so the
#: object stays put while the fingers close.
SUPPORT_MAX_FORCE_N = 1e4
#: Where the object frame is put in the physics world (m): well above anything, no ground is loaded
#: (a dropped object just falls).
OBJECT_POSITION = (0.0, 0.0, 1.0)


def _axes(axes, name: str) -> str:
    if not isinstance(axes, str) or any(a not in "xyz" for a in axes) or len(set(axes)) != len(axes):
        raise ValueError(f"{name} must be distinct letters of 'xyz', got {axes!r}")
    return axes


#: Longest a protocol phase may be (s): a phase is ~0.1–0.25 s of physics per candidate (the shake one
#: period of ``shake_hz``); 10 s is 40× the hold, and ``hold_s = 1e9`` ran without end.
MAX_PHASE_S = 10.0


@dataclass(frozen=True)
class TruthProtocol(Config):
    """The physics ground-truth protocol (see the module docstring). SI units.

    squeeze
        How the hand presses. ``"motors"``: the fingers' bounded position motors close past contact
        (the force is whatever the motors and contacts settle to). ``"pads"``: the hand is rigid at
        the candidate's angles (``HandBody(frozen=True)``); each finger whose pad synthesis placed
        (``GraspCandidate.pads``) gets that pad, and each other finger whose distal link is within
        ``pad_reach_m`` of the object gets a force-controlled pad exactly where it touches, pressing
        along the contact normal; every pad presses ``squeeze_n`` (:mod:`vgrasp.sim.squeeze`): a squeeze
        in newtons, measured back per pad (docs/physics_truth.md). ``"pads"`` is the default: a
        ground truth presses with forces it knows, and against it the rules' F1 on synthesised
        grasps is 0.50 instead of 0.08 (docs/physics_truth.md); the motor squeeze stays for
        comparison and for the motor studies of docs/tuning.md.
    squeeze_n
        The pads' commanded normal force, N. 5 N: the rules' default ``finger_force``, so the
        geometry-only rules and the physics test the same premise.
    pad_torsion
        ``"soft"`` (the default): each pad is a soft finger, as a human finger pad is — it resists a
        moment about its contact normal of up to (2/3)·μ·N·a (:data:`PAD_SPINNING_M` on the pad
        links; PyBullet's pair coefficient is then exactly that, measured by ``vgrasp friction-check
        --test torsion``, docs/physics_truth.md). ``"point"``: point contacts with no torsional
        friction, so a pinch off the centre of mass swings about the pinch line (the truth of the
        earlier pad studies, pinned in ``experiments/sweeps/study_pads.toml``). Only the pad squeeze
        has pads; the other links stay point contacts.
    pad_reach_m
        A distal link this close to the object gets a pad (1 mm: synthesis's contact tolerance,
        plus 1 mm of slack).
    close_s
        Squeeze time with the object still supported. 0.15 s: the bounded finger motors reach their
        torque bound within a few steps; 36 steps at 240 Hz let the contacts settle.
    overshoot
        Drive targets this far past the contact closure, in synergy units (t ∈ [0, 1] spans open →
        closed; 0.1 ≈ 10° per joint), so that every finger in contact keeps pressing.
    finger_torque_nm
        Bound of each finger joint motor, N m. 0.3 N m: fingertip forces of a few newtons (measured
        1–8 N per finger, recorded per candidate), the order of the rules' default ``finger_force``
        of 5 N (docs/rules.md).
    finger_position_gain, finger_velocity_gain
        PyBullet position-motor gains of the fingers. kp = 0.05 makes a finger compliant (it
        corrects 5 % of its error per step, so a squeezed object can find the position where the
        finger forces balance, as soft human fingers let it); with kp = 1 (the tracking hand's
        value) every finger pushes at its torque bound and unequal fingers expel most objects
        (docs/tuning.md).
    palm_max_force_n
        Bound of the palm constraint, N (HandBodyConfig's 60 N: lifts hand + a 0.7 kg gun and shakes them).
    hold_s
        Gravity-only hold after the release (0.25 s: a slipping object moves > 1 cm within it at g).
    shake_accel
        Peak hand acceleration of each shake, m/s². 0.3 g ≈ 2.9 m/s²: a brisk hand motion (hand
        transport peaks at ~2–5 m/s² in reach-to-grasp studies); judgement call.
    shake_hz
        Shake frequency (4 Hz: one period 0.25 s; with 0.3 g the displacement amplitude is 4.7 mm).
    axes
        World axes shaken, in order.
    tolerance_m, rotation_limit_deg
        Success: the object's centre of mass stays within 1 cm (the issue's criterion) of its
        position relative to the palm. The rotation is always measured and reported; a limit is
        optional (None = off, the default): with point pads (``pad_torsion = "point"``) a
        two-finger pinch lets the object swing about the pinch axis while still holding it.
    drop_distance_m, drop_check_s
        After a failure the hand is held still for ``drop_check_s`` more (0.2 s: a free object
        falls 20 cm); an object then further than ``drop_distance_m`` (5 cm) from its reference
        pose has been dropped (rather than merely slipped).
    solver_iterations, timestep_s
        Physics settings (SimConfig). 50 iterations (PyBullet's default, docs/pybullet.md's squeeze test):
        measured on 90 candidates (sphere, pepper shaker, gun), 20 iterations agree with 50 on
        97 % of outcomes at the materials' μ but on 93 % at μ = 1, where 50 holds twice as many
        grasps (11 vs 5): fewer iterations under-resolve friction. 10 iterations agree on 90–93 %.
    """

    what = "protocol"

    squeeze: str = choice("pads", ("pads", "motors"))
    squeeze_n: float = number(5.0, gt=0, le=MAX_SQUEEZE_N, unit="N")
    pad_torsion: str = choice("soft", PAD_TORSIONS)
    pad_reach_m: float = number(0.002, gt=0, unit="m")
    close_s: float = number(0.1, gt=0, le=MAX_PHASE_S, unit="s")
    settle_s: float = number(0.1, gt=0, le=MAX_PHASE_S, unit="s")
    overshoot: float = number(0.1, ge=0)
    finger_torque_nm: float = number(0.3, gt=0, unit="N·m")
    finger_position_gain: float = number(0.05, ge=0)
    finger_velocity_gain: float = number(0.3, ge=0)
    palm_max_force_n: float = number(60.0, gt=0, unit="N")
    hold_s: float = number(0.25, ge=0, le=MAX_PHASE_S, unit="s")
    shake_accel: float = number(0.3 * GRAVITY, ge=0, unit="m/s²")
    shake_hz: float = number(4.0, ge=1.0 / MAX_PHASE_S, unit="Hz")
    axes: str = custom("xyz", _axes)
    tolerance_m: float = number(0.01, gt=0, unit="m")
    rotation_limit_deg: float | None = number(None, gt=0, le=180, unit="degrees", optional=True)
    drop_distance_m: float = number(0.05, gt=0, unit="m")
    drop_check_s: float = number(0.2, gt=0, le=MAX_PHASE_S, unit="s")
    solver_iterations: int = integer(50, ge=1, le=1000)
    # 0.05 s: above it PyBullet's contact resolution degrades visibly; 1/240 s is its default step.
    timestep_s: float = number(1.0 / 240.0, gt=0, le=0.05, unit="s")

    def steps(self, seconds: float) -> int:
        return int(round(seconds / self.timestep_s))

    @property
    def total_steps(self) -> int:
        """Steps of a run that does not stop early."""
        return self.steps(self.close_s) + self.steps(self.hold_s) + len(self.axes) * self.steps(1.0 / self.shake_hz)


@dataclass(frozen=True)
class TruthResult:
    """The physics outcome of one candidate at one μ.

    stable : the success criterion held throughout; dropped : ended beyond ``drop_distance_m``;
    failed_phase : None | "hold" | "shake-x" | ...; max_displacement_m, max_rotation_deg : largest
    excursion from the reference pose in the palm frame (up to the stop); fingers : fingers touching
    at the end of the squeeze; finger_forces_n : their total normal forces (N) then; steps : physics
    steps run; wall_s : compute time. With ``squeeze = "pads"``: pad_fingers, the fingers that got a
    pad, and pad_forces_n, each pad's measured normal force on the object (N, mean over the last
    :data:`PAD_FORCE_AVERAGE_S` of the squeeze).
    """

    stable: bool
    dropped: bool
    failed_phase: str | None
    max_displacement_m: float
    max_rotation_deg: float
    fingers: tuple[str, ...]
    finger_forces_n: tuple[float, ...]
    palm_contact: bool
    steps: int
    wall_s: float = field(default=0.0, compare=False)
    pad_fingers: tuple[str, ...] = ()
    pad_forces_n: tuple[float, ...] = ()

    def to_dict(self) -> dict:
        d = {"stable": self.stable, "dropped": self.dropped, "failed_phase": self.failed_phase,
             "max_displacement_m": self.max_displacement_m, "max_rotation_deg": self.max_rotation_deg,
             "fingers": list(self.fingers), "finger_forces_n": list(self.finger_forces_n),
             "palm_contact": self.palm_contact, "steps": self.steps}
        if self.pad_fingers:
            d.update(pad_fingers=list(self.pad_fingers), pad_forces_n=list(self.pad_forces_n))
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TruthResult":
        return cls(bool(d["stable"]), bool(d["dropped"]), d["failed_phase"], float(d["max_displacement_m"]),
                   float(d["max_rotation_deg"]), tuple(d["fingers"]), tuple(float(f) for f in d["finger_forces_n"]),
                   bool(d["palm_contact"]), int(d["steps"]), pad_fingers=tuple(d.get("pad_fingers", ())),
                   pad_forces_n=tuple(float(f) for f in d.get("pad_forces_n", ())))


#: The pads' measured forces are averaged over this last part of the squeeze (s): one step's reading
#: carries solver noise.
PAD_FORCE_AVERAGE_S = 0.02
#: A pad presses "the commanded force" when its measured force is within this share of it (the
#: ground truth's target: ±20 % on ≥ 90 % of the pads in contact, docs/physics_truth.md).
PAD_FORCE_TOLERANCE = 0.2


class TruthWorld:
    """One worker's physics world for ground-truth runs (one DIRECT client, reused).

    Parameters
    ----------
    model : HandModel
    protocol : TruthProtocol
        Its solver settings configure the Sim; its torque and force bounds the hand.
    reuse_state : bool
        False (default): every candidate runs in a freshly built world (``resetSimulation`` on the
        same client, object and hand loaded again, ~10 ms). True: the world is built once per
        object and μ and each candidate starts from ``restoreState`` — faster, but measured here
        not history-free for compound objects (the mug, 35 convex parts: 2 of 10 outcomes changed
        in the 7th decimal when the candidates ran in another order; single hulls matched exactly),
        and a resumed or distributed sweep must not depend on which candidates a worker ran before.
    hand_visuals : bool or None
        Load the hand with its visual shapes. None (default): only while an observer watches the
        steps (``sim.observe``, e.g. :mod:`vgrasp.render.grasps` drawing the run); otherwise the hand
        has none — the same dynamics and outcomes (tested), half the hand's load time
        (``vgrasp bench``'s ``truth_visuals_off_ratio``, docs/physics_truth.md).
    """

    def __init__(self, model: HandModel, protocol: TruthProtocol | None = None, *, reuse_state: bool = False,
                 hand_visuals: bool | None = None):
        self.model = model
        self.hand_visuals = hand_visuals
        self.reuse_state = bool(reuse_state)
        self.protocol = protocol or TruthProtocol()
        p = self.protocol
        self.sim = Sim(SimConfig(timestep_s=p.timestep_s, solver_iterations=p.solver_iterations))
        self.hand_config = HandBodyConfig(palm_max_force_n=p.palm_max_force_n, finger_max_torque_nm=p.finger_torque_nm,
                                          finger_position_gain=p.finger_position_gain,
                                          finger_velocity_gain=p.finger_velocity_gain)
        self._scene_key: tuple | None = None
        self._state: int | None = None
        self.hand: HandBody | None = None
        self.body: ObjectBody | None = None
        self.scenes_built = 0

    def close(self) -> None:
        self.sim.close()

    def _visual(self) -> bool:
        return self.sim.observed if self.hand_visuals is None else bool(self.hand_visuals)

    # -- scene --------------------------------------------------------------------------------------
    def _scene(self, spec: ObjectSpec, friction: float) -> None:
        key = (spec.name, str(spec.mesh), repr(spec.scale), spec.material, float(friction), self._visual())
        if key == self._scene_key and self.reuse_state:
            self.sim.client.restoreState(self._state)
            return
        sim = self.sim
        sim.reset()
        self.body = load_object(sim, spec, OBJECT_POSITION)
        sim.client.changeDynamics(self.body.body_id, -1, lateralFriction=float(friction))
        far = np.asarray(OBJECT_POSITION) + [0.0, 0.0, 0.5]
        self.hand = HandBody(sim, self.model, far, np.eye(3), None, self.hand_config, visual=self._visual())
        self._state = sim.client.saveState()
        self._scene_key = key
        self.scenes_built += 1

    def _pad_scene(self, spec: ObjectSpec, friction: float, pos, rot, q, placed=None) -> tuple[HandBody, list[int]]:
        """A fresh world with the object and the rigid pad hand at the candidate's pose. A finger whose
        pad synthesis placed (``placed`` (5, 2) rows ``(s, roll)``, NaN where none: the candidate's
        ``pads``) gets exactly that pad (:meth:`~vgrasp.hand.pads.PadConfig.placed`); every other
        finger whose distal capsule is within ``pad_reach_m`` of the object gets its pad where the
        capsule is closest to it, aimed along that direction (so it presses along the contact
        normal). Returns (hand, the fingers with a pad)."""
        p, sim = self.protocol, self.sim
        sim.reset()
        c = sim.client
        self.body = load_object(sim, spec, OBJECT_POSITION)
        obj = self.body.body_id
        c.changeDynamics(obj, -1, lateralFriction=float(friction))
        # the probe: each distal capsule as a static body at its pose (the model's kinematics, the
        # frames the rigid hand's links have); 5 primitives instead of a second hand (~40 ms a load)
        base = PadConfig()
        fractions, axes, on = base.fraction_array().copy(), base.axis_array().copy(), []
        placed = np.full((5, 2), np.nan) if placed is None else np.asarray(placed, dtype=float)
        given = ~np.isnan(placed[:, 0])
        if given.any():
            exact = PadConfig.placed(np.where(given, placed[:, 0], fractions), np.where(given, placed[:, 1], 0.0))
            fractions[given], axes[given] = exact.fraction_array()[given], exact.axis_array()[given]
        origins, rots = distal_frames(self.model, q)
        for f, finger in enumerate(self.model.fingers):
            if given[f]:
                on.append(f)
                continue
            cyl, cz = capsule_segment(float(finger.lengths[2]), finger.radius, distal=True)
            r_w = rot @ rots[f]
            o_w = pos + rot @ origins[f]
            shape = c.createCollisionShape(pybullet.GEOM_CAPSULE, radius=finger.radius, height=cyl)
            probe = c.createMultiBody(0.0, shape, -1, basePosition=(o_w + cz * r_w[:, 2]).tolist(),
                                      baseOrientation=mat_to_quat(r_w).tolist())
            points = c.getClosestPoints(probe, obj, p.pad_reach_m)
            c.removeBody(probe)
            if not points:
                continue
            near = min(points, key=lambda cp: cp[8])
            local = r_w.T @ (np.asarray(near[5]) - o_w)  # on the capsule, in the distal link frame
            z = min(max(float(local[2]), cz - cyl / 2), cz + cyl / 2)
            v = local - [0.0, 0.0, z]
            n = float(np.linalg.norm(v))
            if n < 1e-9:
                continue
            fractions[f], axes[f] = z / float(finger.lengths[2]), v / n
            on.append(f)
        pads = PadConfig(axes=tuple(map(tuple, axes)), fractions=tuple(fractions))
        self.hand = HandBody(sim, self.model, pos, rot, q, self.hand_config, pads=pads, frozen=True,
                             visual=self._visual())
        if p.pad_torsion == "soft":
            for link in self.hand.pad_joints:
                c.changeDynamics(self.hand.body, link, spinningFriction=PAD_SPINNING_M)
        self._scene_key = None  # this world is the candidate's own
        self.scenes_built += 1
        return self.hand, on

    # -- one candidate ------------------------------------------------------------------------------
    def run(self, spec: ObjectSpec, candidate, friction: float, synergy=None,
            squeeze_n: float | None = None) -> TruthResult:
        """Run the protocol on ``candidate`` (a :class:`~vgrasp.geometry.candidates.GraspCandidate`,
        object frame) with the object's friction set to ``friction``.

        ``synergy`` : the hand's :class:`~vgrasp.geometry.candidates.ClosingSynergy` (default: the
        model's) — the overshoot direction. ``squeeze_n`` : the pads' commanded normal force for this
        run (N; default the protocol's ``squeeze_n``; the pad squeeze only).
        """
        if not (math.isfinite(friction) and friction >= 0):
            raise ValueError(f"friction must be a finite number >= 0, got {friction}")
        if squeeze_n is not None:
            if self.protocol.squeeze != "pads":
                raise ValueError(f"squeeze_n needs the pad squeeze, the protocol's is {self.protocol.squeeze!r}")
            squeeze_n = check_number(squeeze_n, "squeeze_n", gt=0, le=MAX_SQUEEZE_N, unit="N")  # as the protocol's own
        from ..geometry.candidates import synergy_for

        t0 = time.perf_counter()
        p = self.protocol
        pads_mode = p.squeeze == "pads"
        origin = np.asarray(OBJECT_POSITION, dtype=float)
        pos = origin + candidate.palm_position
        rot = np.asarray(candidate.palm2world)
        q_contact = np.asarray(candidate.angles)
        if pads_mode:
            hand, pad_on = self._pad_scene(spec, friction, pos, rot, q_contact, candidate.pads)
            q_target = q_contact
        else:
            self._scene(spec, friction)
            hand, pad_on = self.hand, []
            syn = synergy or synergy_for(self.model)
            closure = np.nan_to_num(np.asarray(candidate.closure, dtype=float), nan=0.0)
            q_target = self.model.clamp(q_contact + p.overshoot * syn.delta * (closure < 1.0)[:, None])
        c = self.sim.client
        body = self.body
        obj_id = body.body_id
        body.set_pose(OBJECT_POSITION)
        hand.reset_to(pos, rot, q_contact)
        com_p, com_q = c.getBasePositionAndOrientation(obj_id)
        support = c.createConstraint(obj_id, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], com_p,
                                     childFrameOrientation=com_q)
        c.changeConstraint(support, com_p, jointChildFrameOrientation=com_q, maxForce=SUPPORT_MAX_FORCE_N)
        hand.drive(pos, rot, q_target)
        sim_step = self.sim.step  # one step at a time, seen by the sim's observers (Sim.observe)
        n_close = p.steps(p.close_s)
        pad_sum = np.zeros(5)
        if pads_mode:
            sq = PadSqueeze(hand)
            forces_cmd = np.zeros(5)
            forces_cmd[pad_on] = p.squeeze_n if squeeze_n is None else squeeze_n
            sq.squeeze(forces_cmd)
            n_ramp, n_avg = max(1, n_close // 2), max(1, min(n_close, p.steps(PAD_FORCE_AVERAGE_S)))

            def step():
                sq.apply()
                sim_step()

            for k in range(n_close):
                sq.scale = min(1.0, (k + 1) / n_ramp)
                step()
                if k >= n_close - n_avg:
                    pad_sum += sq.pad_forces(obj_id)
            pad_forces = pad_sum / n_avg
        else:
            step = sim_step
            for _ in range(n_close):
                step()
        steps = n_close
        fc = contacts_from_pybullet(c.getContactPoints(bodyA=hand.body, bodyB=obj_id), obj_id, hand.link_map,
                                    hand.body)
        fingers = tuple(FINGERS[i] for i in fc.fingers.tolist())
        forces = tuple(round(float(f), 6) for f in fc.forces.tolist())
        palm_contact = fc.palm is not None
        c.removeConstraint(support)
        # settle: the support becomes a pure gravity compensation (no position hold), so the object
        # can move to where the finger forces balance before the test starts
        lift = [0.0, 0.0, body.mass * self.sim.config.gravity]
        n_settle = p.steps(p.settle_s)
        for _ in range(n_settle):
            c.applyExternalForce(obj_id, -1, lift, c.getBasePositionAndOrientation(obj_id)[0], pybullet.WORLD_FRAME)
            step()
        steps += n_settle

        body_pose = c.getBasePositionAndOrientation
        inv = c.invertTransform
        mul = c.multiplyTransforms
        hb = hand.body

        def relative():
            pp, pq = body_pose(hb)
            op, oq = body_pose(obj_id)
            ip, iq = inv(pp, pq)
            return mul(ip, iq, op, oq)

        ref_p, ref_q = relative()
        tol = p.tolerance_m
        rot_lim = math.inf if p.rotation_limit_deg is None else p.rotation_limit_deg
        max_d, max_r = 0.0, 0.0
        failed = None

        def check() -> bool:
            nonlocal max_d, max_r
            rp, rq = relative()
            d = math.dist(rp, ref_p)
            r = quat_angle_deg(rq, ref_q)
            if d > max_d:
                max_d = d
            if r > max_r:
                max_r = r
            return d <= tol and r <= rot_lim

        phases = [("hold", None)] + [(f"shake-{a}", "xyz".index(a)) for a in p.axes]
        omega = 2 * math.pi * p.shake_hz
        amp = p.shake_accel / (omega * omega)
        for name, axis in phases:
            n = p.steps(p.hold_s) if axis is None else p.steps(1.0 / p.shake_hz)
            for k in range(n):
                if axis is not None and amp > 0:
                    target = pos.copy()
                    target[axis] += amp * (1.0 - math.cos(omega * (k + 1) * p.timestep_s))
                    hand.drive(target, rot, q_target)
                step()
                steps += 1
                if not check():
                    failed = name
                    break
            if failed:
                break
        dropped = False
        if failed:
            # slipped or fell out? keep the hand where it is for a moment and look again
            n = p.steps(p.drop_check_s)
            for _ in range(n):
                step()
            steps += n
            rp, _ = relative()
            dropped = math.dist(rp, ref_p) > p.drop_distance_m
        return TruthResult(stable=failed is None, dropped=dropped, failed_phase=failed, max_displacement_m=round(max_d, 9),
                           max_rotation_deg=round(max_r, 6), fingers=fingers, finger_forces_n=forces,
                           palm_contact=palm_contact, steps=steps, wall_s=time.perf_counter() - t0,
                           pad_fingers=tuple(FINGERS[f] for f in pad_on),
                           pad_forces_n=tuple(round(float(pad_forces[f]), 6) for f in pad_on) if pads_mode else ())


__all__ = ["OBJECT_POSITION", "PAD_CONTACT_RADIUS_M", "PAD_FORCE_TOLERANCE", "PAD_SPINNING_M", "TruthProtocol",
           "TruthResult", "TruthWorld"]
