"""A squeeze in newtons: the ground-truth hand's pads pressed with commanded normal forces.

The hand is a :class:`~vgrasp.sim.hand_body.HandBody` loaded with pads
(:class:`~vgrasp.hand.pads.PadConfig`): under each fingertip pad a prismatic joint along the pad
normal. :class:`PadSqueeze` drives each squeezed pad joint with a velocity motor whose target
(:data:`PAD_SPEED_M_S`, outward) the object blocks, so the motor pushes at its force bound: the
commanded force plus the pad link's own weight along the axis (re-sent before every step, the
ramp scales it). The rest of the finger is held by its position motors, or the hand is rigid
(``HandBody(frozen=True)``: fixed finger joints, the pads its only degrees of freedom; what the
Coulomb tests use, since position-motor fingers chatter under the squeeze). The pad's only free
direction is its normal, so at rest the contact force along the normal is the commanded force to
within the solver's convergence (more iterations, closer: docs/physics_truth.md); the measured force
is read back from ``getContactPoints`` (:meth:`PadSqueeze.pad_forces`) and is what the Coulomb
tests use. docs/physics_truth.md has the measurements, and why not raw joint torques.

Pads that are not squeezed are held at the tracking hand's surface (q = 0) by a position motor.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet

from ..units import FINGERS, quat_to_mat
from .hand_body import HandBody

#: Force bound of the position motor that parks an unsqueezed pad at q = 0 (N): well above any
#: contact force it meets (a parked pad is not meant to press).
PARKED_PAD_FORCE_N = 50.0
#: Target speed of a squeezing pad's velocity motor (m/s, outward). A pad blocked by the object
#: cannot reach it, so its motor saturates at its force bound: the commanded force. A pad that
#: finds nothing moves out (its 6 mm travel in 0.03 s) and stops at its joint limit, where a
#: raw joint force overshoots the limit by centimetres in one step. 0.2 m/s with 20 g pads: the
#: fastest-converging pair measured at 50 solver iterations (docs/physics_truth.md).
PAD_SPEED_M_S = 0.2
#: The largest commanded force per pad (N) the squeeze is measured to press: `vgrasp friction-check
#: --squeeze S --mass 0.05 0.4` keeps worst_ratio_dev at 0.0072 with every pad at the command for
#: S = 15, 20 and 30 N; at 40 N the pads press 30–40 N and the check fails (ratio 2.2). Commands
#: above it are refused (the friction check, the truth's squeeze, `vgrasp grasps --squeeze`).
MAX_SQUEEZE_N = 30.0
#: getContactPoints field indices (PyBullet's documented order).
_LINK_A, _NORMAL_FORCE = 3, 9


class PadSqueeze:
    """Commanded pad forces on a pad hand (see the module docstring).

    Parameters
    ----------
    hand : HandBody
        Loaded with ``pads``.
    """

    def __init__(self, hand: HandBody):
        if not hand.pad_joints:
            raise ValueError("PadSqueeze needs a HandBody loaded with pads (HandBody(..., pads=PadConfig()))")
        self.hand = hand
        self.client = hand.sim.client
        self.links = list(hand.pad_joints)  # pad link index == its joint index
        self._finger_of = {link: f for f, link in enumerate(self.links)}
        self.commanded = np.zeros(5)  # N, per finger (0 = not squeezed)
        self._applied: list[float] = []
        self._active: list[int] = []
        self.scale = 1.0
        self.park()

    # -- setting -------------------------------------------------------------------------------
    def reset(self) -> None:
        """Pads back to q = 0 at rest, nothing squeezed."""
        for j in self.links:
            self.client.resetJointState(self.hand.body, j, 0.0, 0.0)
        self.park()

    def park(self, fingers=range(5)) -> None:
        """Hold these pads at q = 0 (position motor) and stop squeezing them."""
        fingers = list(fingers)
        joints = [self.links[f] for f in fingers]
        n = len(joints)
        self.client.setJointMotorControlArray(self.hand.body, joints, pybullet.POSITION_CONTROL, [0.0] * n,
                                              [0.0] * n, [PARKED_PAD_FORCE_N] * n, [1.0] * n, [0.3] * n)
        for f in fingers:
            self.commanded[f] = 0.0
        self._refresh()

    def squeeze(self, forces_n) -> None:
        """Command normal forces (5,) N per finger; a finger with 0 (or NaN) is parked.

        :meth:`apply` must then run before every physics step (it sets the pad motors' bounds). ``scale`` (a ramp factor in [0, 1]) multiplies every commanded force.
        """
        f = np.broadcast_to(np.asarray(forces_n, dtype=float), (5,))
        bad = [float(v) for v in f if math.isfinite(v) and v < 0]
        if bad:
            raise ValueError(f"pad forces must be >= 0 N, got {bad}")
        on = [i for i in range(5) if math.isfinite(f[i]) and f[i] > 0]
        off = [i for i in range(5) if i not in on]
        if off:
            self.park(off)
        for i in on:
            self.commanded[i] = float(f[i])
        self._refresh()

    def _refresh(self) -> None:
        """Recompute the applied joint forces: commanded force + the pad's weight along its axis."""
        self._active = [f for f in range(5) if self.commanded[f] > 0]
        if not self._active:
            self._applied = []
            return
        c = self.client
        g = self.hand.sim.config.gravity
        states = c.getLinkStates(self.hand.body, [self.links[f] for f in self._active])
        axes = self.hand.pads.axis_array()
        self._weights = []
        for f, s in zip(self._active, states):
            a_world = quat_to_mat(s[5]) @ axes[f]
            m = c.getDynamicsInfo(self.hand.body, self.links[f])[0]
            self._weights.append(m * g * float(a_world[2]))
        self._applied = [self.commanded[f] for f in self._active]

    def apply(self) -> None:
        """Apply the pad forces for the next physics step (call before every ``stepSimulation``)."""
        if not self._active:
            return
        s = self.scale
        forces = [s * f + w for f, w in zip(self._applied, self._weights)]
        joints = [self.links[f] for f in self._active]
        self.client.setJointMotorControlArray(self.hand.body, joints, pybullet.VELOCITY_CONTROL,
                                              targetVelocities=[PAD_SPEED_M_S] * len(joints), forces=forces)

    # -- reading -------------------------------------------------------------------------------
    def near(self, object_id: int, reach_m: float) -> list[int]:
        """Fingers whose pad is within ``reach_m`` of the object (touching or about to)."""
        c = self.client
        out = []
        for f, link in enumerate(self.links):
            if c.getClosestPoints(self.hand.body, object_id, reach_m, linkIndexA=link):
                out.append(f)
        return out

    def pad_forces(self, object_id: int) -> np.ndarray:
        """Measured normal force (5,) N on the object per pad (sum over the pad's contact points)."""
        out = np.zeros(5)
        fo = self._finger_of
        for cp in self.client.getContactPoints(bodyA=self.hand.body, bodyB=object_id):
            f = fo.get(cp[_LINK_A])
            if f is not None:
                out[f] += cp[_NORMAL_FORCE]
        return out

    def pad_joint_positions(self) -> np.ndarray:
        """Pad extensions (5,) m (q > 0: out of the finger)."""
        return np.array([s[0] for s in self.client.getJointStates(self.hand.body, self.links)])


def pad_names(fingers) -> tuple[str, ...]:
    return tuple(FINGERS[f] for f in fingers)


__all__ = ["PARKED_PAD_FORCE_N", "PadSqueeze", "pad_names"]
