"""The grasp engine: per frame, FSM + rules -> attach / hold / release (+ snapback), with events.

Call :meth:`GraspEngine.step` once per frame *after* :meth:`vgrasp.tracking.HandTracker.step`
(which has driven the physics hands and stepped the physics). Per tracked side:

1. the grab/pinch FSM (:class:`vgrasp.gestures.grab.GraspFSM`, thresholds from the hand id's
   calibrated thumb metacarpal ``m``) is fed the tracked hand;
2. the physics contacts between that hand and every registered object are read and aggregated per
   finger into one checked record (:func:`vgrasp.contacts.contacts_from_pybullet`); PyBullet is asked
   for a hand's points at most once per physics state (:meth:`GraspEngine.contact_points`), and the
   two-hand step and the session's contact test reuse that read;
3. not holding: when the FSM is in the gesture state and an object's contacts pass Rule 1, Rule 2
   and anti-disturbance (:func:`vgrasp.rules.evaluate`), the object's frame is fixed to the palm by a
   constraint at the current relative pose (attach), and the FSM moves to S3;
4. holding: the object is released when the FSM leaves the gesture state — then snapback (seed 001
   eqs 7–10) puts the object back where it was when the release began — or when the rules fail
   (tracking loss included) continuously for longer than ``hold_grace_s``.

Every decision is an :class:`Event` with time, frame, reason and the explain record.

**Two-hand grasps** (``two_hands=True``, the default; docs/rules.md "Two-hand grasps"): when neither hand
holds anything and both touch the same object, the hands' pooled contacts are judged as two *virtual
fingers* — all of one hand's points on the object aggregated into one contact (the ``thumb`` row of the
explain record: the right hand), all of the other's into another (``index``: the left hand) — by the same
rules. Rule 1's thumb condition is thus met by the opposition between the hands, whatever their own
thumbs do; Rule 2 needs the two hands' mean normals to oppose; anti-disturbance needs their squeeze to
carry the object. No gesture state is required (a squeeze between two palms leaves both hands open). The
object is fixed to the right palm; it is held while the pooled contacts or either hand's own contacts
pass the rules, and released when both fail for longer than ``hold_grace_s`` (both let go). Its events
have ``side = "both"`` and name the hands (``"hands": ["right", "left"]``).
"""
from __future__ import annotations

import collections
import math
import numbers
from dataclasses import dataclass, field, replace
from typing import Any

import pybullet

from .config import GraspConfig
from .contacts import FingerContacts, contacts_from_pybullet, pooled_from_pybullet
from .gestures.grab import GraspFSM, HandState, apply_snapback, scale_length
from .leap.frame import Frame
from .rules import ObjectProps, evaluate
from .tracking import HandTracker

#: Force bound of the attach constraint (N). Far above any hand-held object's weight and inertial
#: load (a 1 kg object shaken at 5 g is ~50 N) so a held object follows the palm rigidly, yet finite
#: so an object pinned against the world cannot fling the hand.
ATTACH_MAX_FORCE_N = 500.0
#: Hand acceleration estimates (from successive palm velocities) are clipped to this magnitude
#: (m/s²): Leap velocities are noisy, and a human hand rarely exceeds ~50 m/s² (fast flapping).
MAX_HAND_ACCELERATION = 50.0

_NO_CONTACTS = contacts_from_pybullet((), -1, {})

#: The two sides of a two-hand grasp, in the order of its virtual fingers (thumb row, index row); the
#: object is fixed to the first one's palm. ``Event.side`` of a two-hand grasp's events.
TWO_HANDS = ("right", "left")
BOTH = "both"

EVENT_KINDS = ("gesture_enter", "gesture_leave", "attach", "release", "snapback", "rules_failing",
               "tracking_lost")


@dataclass(frozen=True)
class Event:
    """One engine decision.

    t : s (frame time); frame : frame id; side : hand side; kind : one of :data:`EVENT_KINDS`;
    object : body id or None; reason : words; explain : the rule explain record (dict) when rules
    were evaluated; data : anything else (e.g. snapback details).
    """

    t: float
    frame: int
    side: str
    kind: str
    object: int | None = None
    reason: str = ""
    explain: dict | None = None
    data: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {"t": round(self.t, 6), "frame": self.frame, "side": self.side, "event": self.kind,
               "object": self.object, "reason": self.reason}
        if self.explain is not None:
            out["explain"] = self.explain
        if self.data:
            out.update(self.data)
        return out


@dataclass
class _Side:
    hand_id: int | None = None
    fsm: GraspFSM | None = None
    held: int | None = None
    constraint: int | None = None
    fail_since: float | None = None
    last_seen: float | None = None
    last_velocity: Any = None  # the palm velocity (3,) m/s at last_t
    last_t: float | None = None
    state: HandState | None = None


@dataclass
class _Pair:
    """A two-hand hold: the object, the constraint to the anchor (first) hand's palm, the failing clock."""

    obj: int
    constraint: int
    fail_since: float | None = None


class GraspEngine:
    """Attach / hold / release objects with the physics hands of a :class:`HandTracker`.

    Parameters
    ----------
    tracker : HandTracker
        Owns the sim and the hand bodies; the engine reads its bodies and models.
    config : GraspConfig
    two_hands : bool
        Judge and hold objects squeezed between both hands (module doc).
    max_events : int or None
        Keep only the latest this many events in :attr:`events` (a session of unbounded length: the
        live loop); None (default) keeps all. :attr:`events_total` counts every event either way.
    """

    def __init__(self, tracker: HandTracker, config: GraspConfig | None = None, *, two_hands: bool = True,
                 max_events: int | None = None):
        self.tracker = tracker
        self.two_hands = bool(two_hands)
        self.pair: _Pair | None = None  # the current two-hand hold
        self.sim = tracker.sim
        self.config = config or GraspConfig()
        self.objects: dict[int, ObjectProps] = {}
        self.sides: dict[str, _Side] = {}
        if max_events is not None and not (isinstance(max_events, numbers.Integral)
                                           and not isinstance(max_events, bool) and max_events >= 1):
            raise ValueError(f"max_events must be an integer >= 1 or None, got {max_events!r:.40}")
        self.events: list[Event] | collections.deque = [] if max_events is None else collections.deque(maxlen=int(max_events))
        self.events_total = 0  # every event emitted, also those a bounded list no longer keeps
        self.last_explain: dict = {}  # side -> the latest Explain record (rules evaluated)
        self.last_step: dict = {}  # side -> the FSM's GestureStep of the latest frame
        # bound once: BulletClient.__getattr__ builds a new functools.partial on every access
        self._contact_points = self.sim.client.getContactPoints
        # getContactPoints results of the current physics state: {(hand body, object or None): points},
        # valid while sim.steps == self._read_at and the engine has not changed the world
        self._read: dict = {}
        self._read_at = -1

    # -- setup -----------------------------------------------------------------------------------
    def register_object(self, body: int, props: ObjectProps) -> None:
        """Make a body graspable (others, e.g. the table, are ignored)."""
        self.objects[int(body)] = props

    def held(self, side: str) -> int | None:
        """What ``side`` holds, alone or with the other hand."""
        if self.pair is not None and side in TWO_HANDS:
            return self.pair.obj
        s = self.sides.get(side)
        return None if s is None else s.held

    def held_objects(self) -> set[int]:
        """Every object held now, by one hand or by both."""
        out = {s.held for s in self.sides.values() if s.held is not None}
        if self.pair is not None:
            out.add(self.pair.obj)
        return out

    # -- per frame -------------------------------------------------------------------------------
    def step(self, frame: Frame) -> list[Event]:
        """Run the FSM and the rules for every tracked side; return this frame's events."""
        out: list[Event] = []
        seen = set()
        for hand in frame.hands:
            body = self.tracker.bodies.get(hand.side)
            if body is None:
                continue
            seen.add(hand.side)
            out.extend(self._step_hand(frame, hand, body))
        for side, s in self.sides.items():  # tracked before, missing now: tracking loss
            if side not in seen and s.held is not None:
                out.extend(self._hold_without_hand(frame, side, s))
        if self.two_hands:
            out.extend(self._step_two_hands(frame, seen))
        if out:
            self.events.extend(out)
            self.events_total += len(out)
        return out

    def _side(self, hand, body) -> _Side:
        s = self.sides.get(hand.side)
        if s is None:
            s = self.sides[hand.side] = _Side()
        if s.hand_id != hand.hand_id or s.fsm is None:
            # a new hand id: the device refitted its model, so a new m and an empty history. A held
            # object stays held; from now on the rules (and their grace period) decide its release
            # until the new FSM has entered and left the gesture state.
            s.hand_id = hand.hand_id
            s.fsm = GraspFSM(scale_length(body.model, self.config), self.config)
            s.last_velocity = None
        return s

    def _acceleration(self, v, last_v, last_t: float | None, t: float):
        """The palm's acceleration ``[ax, ay, az]`` m/s² from its velocities ``v`` at ``t`` and
        ``last_v`` at ``last_t`` (m/s, (3,) arrays), clipped to :data:`MAX_HAND_ACCELERATION`; None
        when unknown or when the disturbance model leaves it out."""
        if not self.config.hand_acceleration or last_v is None or last_t is None or not t > last_t:
            return None
        dt = t - last_t
        a = [(x - y) / dt for x, y in zip(v.tolist(), last_v.tolist())]
        n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        if n > MAX_HAND_ACCELERATION:
            a = [x * (MAX_HAND_ACCELERATION / n) for x in a]
        return a

    def contact_points(self, side: str, obj: int | None = None) -> list:
        """``getContactPoints`` of ``side``'s hand body (with ``obj`` only, when given) in the current physics
        state, asked of PyBullet at most once: a read of all the hand's points also serves each object
        (PyBullet's own filter by both bodies gives the same points in the same order)."""
        return self._points(self.tracker.bodies[side].body, obj)

    def _points(self, hand_body: int, obj: int | None = None) -> list:
        read = self._read
        if self._read_at != self.sim.steps:
            read.clear()
            self._read_at = self.sim.steps
        pts = read.get((hand_body, None))
        if pts is not None:
            return pts if obj is None else [p for p in pts if p[2] == obj]
        pts = read.get((hand_body, obj))
        if pts is None:
            pts = read[hand_body, obj] = (self._contact_points(bodyA=hand_body) if obj is None
                                          else self._contact_points(bodyA=hand_body, bodyB=obj))
        return pts

    def _world_changed(self) -> None:
        """A constraint or a pose the engine set: the next read asks PyBullet again."""
        self._read_at = -1

    def _touched(self, side: str) -> set[int]:
        """The registered objects ``side``'s hand has contact points with (== ``set(contacts(side))``)."""
        objects = self.objects
        return {p[2] for p in self.contact_points(side) if p[2] in objects}

    def contacts(self, side: str) -> dict[int, FingerContacts]:
        """The hand's current contacts with registered objects, aggregated per finger: ``{body: FingerContacts}``."""
        body = self.tracker.bodies[side]
        by_obj: dict[int, list] = {}
        for p in self._points(body.body):
            if p[2] in self.objects:
                by_obj.setdefault(p[2], []).append(p)
        return {o: contacts_from_pybullet(v, o, body.link_map, body.body) for o, v in sorted(by_obj.items())}

    def _held_contacts(self, body, obj: int) -> FingerContacts:
        """The hand's contacts with the one object it holds (== ``contacts(side).get(obj)``).

        Unless all the hand's points were read already, PyBullet filters by both bodies itself: the
        same points in the same order, without the hand's other contacts (e.g. with the table).
        """
        pts = self._points(body.body, obj)
        return contacts_from_pybullet(pts, obj, body.link_map, body.body) if pts else _NO_CONTACTS

    def evaluate(self, side: str, obj: int, contacts: FingerContacts, hand_acceleration=None):
        """The rules on one object's aggregated contacts; returns the explain record.

        The wrench LP and the torque rule take moments about the centre of mass: with either on and no
        ``com`` registered, it is the body's own now (PyBullet's base position is its centre of mass; the
        contacts are in world coordinates too), not the mean contact position, which lies on a pinch's
        axis and so would let every pinch pass the torque rule."""
        props = self.objects[obj]
        cfg = self.config
        if props.com is None and (cfg.wrench or cfg.torque):
            props = replace(props, com=tuple(self.sim.client.getBasePositionAndOrientation(obj)[0]))
        return evaluate(contacts, props, cfg, hand_acceleration=hand_acceleration)

    def _step_hand(self, frame: Frame, hand, body) -> list[Event]:
        t, fid, side = frame.timestamp, frame.frame_id, hand.side
        s = self._side(hand, body)
        ev: list[Event] = []
        gs = s.fsm.update(hand, t)
        self.last_step[side] = gs
        s.state = s.fsm.last_state
        s.last_seen = t
        # the velocities are kept every frame; the acceleration is worked out only where the rules run
        v, last_v, last_t = hand.palm_velocity, s.last_velocity, s.last_t
        s.last_velocity, s.last_t = v, t
        if gs.entered:
            ev.append(Event(t, fid, side, "gesture_enter", reason=f"{gs.entered} value below G_T"))
        if gs.left:
            ev.append(Event(t, fid, side, "gesture_leave", reason=f"{gs.released_gesture} value reached R_T"))
        if self.pair is not None and side in TWO_HANDS:
            return ev  # held with the other hand: the two-hand step decides
        if s.held is not None:
            if gs.left:
                ev.extend(self._release(frame, side, s, "the hand left the gesture state", gs.snapback))
                return ev
            contacts = self._held_contacts(body, s.held)
            ex = self.evaluate(side, s.held, contacts, self._acceleration(v, last_v, last_t, t))
            self.last_explain[side] = ex
            if ex.grasped:
                s.fail_since = None
            else:
                if s.fail_since is None:
                    s.fail_since = t
                    ev.append(Event(t, fid, side, "rules_failing", s.held, "rules fail; grace period starts",
                                    ex.to_dict()))
                if t - s.fail_since > self.config.hold_grace_s:
                    ev.extend(self._release(frame, side, s, f"rules failed for more than {self.config.hold_grace_s} s",
                                            None, ex.to_dict()))
            return ev
        if s.fsm.in_gesture:
            acc = self._acceleration(v, last_v, last_t, t)
            for obj, contacts in self.contacts(side).items():
                ex = self.evaluate(side, obj, contacts, acc)
                self.last_explain[side] = ex
                if ex.grasped:
                    ev.append(self._attach(frame, side, s, obj, "rules passed in the gesture state", ex.to_dict()))
                    break
        return ev

    def _hold_without_hand(self, frame: Frame, side: str, s: _Side) -> list[Event]:
        t = frame.timestamp
        ev = []
        if s.fail_since is None:
            s.fail_since = s.last_seen if s.last_seen is not None else t
            ev.append(Event(t, frame.frame_id, side, "tracking_lost", s.held, "the hand is not tracked; grace period starts"))
        if t - s.fail_since > self.config.hold_grace_s:
            ev.extend(self._release(frame, side, s, f"tracking lost for more than {self.config.hold_grace_s} s", None))
        return ev

    # -- two hands -------------------------------------------------------------------------------------
    def pooled_contacts(self, obj: int) -> FingerContacts:
        """Both hands' contacts with ``obj`` as two virtual fingers: every point of the first of
        :data:`TWO_HANDS` aggregated as the thumb row, every point of the second as the index row (a hand
        without contact, or untracked, gives no row). The points are the frame's read
        (:meth:`contact_points`)."""
        bodies = self.tracker.bodies
        hands = [(self._points(bodies[side].body, obj), bodies[side].link_map, bodies[side].body) if side in bodies
                 else ((), {}, None) for side in TWO_HANDS]
        return pooled_from_pybullet(hands, obj)

    def _step_two_hands(self, frame: Frame, seen: set) -> list[Event]:
        if self.pair is None and not seen.issuperset(TWO_HANDS):
            return []  # not both hands tracked: nothing to judge
        t, fid = frame.timestamp, frame.frame_id
        data = {"hands": list(TWO_HANDS)}
        if self.pair is None:
            if any(self.held(side) is not None for side in TWO_HANDS):
                return []
            touched = [self._touched(side) for side in TWO_HANDS]
            for obj in sorted(set.intersection(*touched)):
                ex = self.evaluate(BOTH, obj, self.pooled_contacts(obj))
                self.last_explain[BOTH] = ex
                if ex.grasped:
                    return [self._attach_pair(frame, obj, ex.to_dict(), data)]
            return []
        p = self.pair
        ex = self.evaluate(BOTH, p.obj, self.pooled_contacts(p.obj))
        self.last_explain[BOTH] = ex
        grips = ex.grasped or any(
            side in seen and self.evaluate(side, p.obj, self._held_contacts(self.tracker.bodies[side], p.obj)).grasped
            for side in TWO_HANDS)
        if grips:
            p.fail_since = None
            return []
        ev = []
        if p.fail_since is None:
            p.fail_since = t
            ev.append(Event(t, fid, BOTH, "rules_failing", p.obj, "neither the two hands nor either hand alone grip; "
                            "grace period starts", ex.to_dict(), data))
        if t - p.fail_since > self.config.hold_grace_s:
            self.sim.client.removeConstraint(p.constraint)
            self._world_changed()
            self.pair = None
            ev.append(Event(t, fid, BOTH, "release", p.obj,
                            f"both hands let go for more than {self.config.hold_grace_s} s", ex.to_dict(), data))
        return ev

    def _attach_pair(self, frame: Frame, obj: int, explain: dict, data: dict) -> Event:
        anchor = self.tracker.bodies[TWO_HANDS[0]]
        constraint, op = self._fix_to_palm(anchor.body, obj)
        self.pair = _Pair(obj, constraint)
        return Event(frame.timestamp, frame.frame_id, BOTH, "attach", obj,
                     "the two hands' pooled contacts pass the rules", explain,
                     dict(data, object_position=[round(v, 6) for v in op]))

    def _fix_to_palm(self, hand_body: int, obj: int) -> tuple[int, tuple]:
        """A fixed constraint holding ``obj`` at its current pose relative to the palm; (id, object position)."""
        c = self.sim.client
        hp, hq = c.getBasePositionAndOrientation(hand_body)
        op, oq = c.getBasePositionAndOrientation(obj)
        ip, iq = c.invertTransform(hp, hq)
        rp, rq = c.multiplyTransforms(ip, iq, op, oq)  # object pose in the palm frame
        constraint = c.createConstraint(hand_body, -1, obj, -1, pybullet.JOINT_FIXED, [0, 0, 0],
                                        list(rp), [0, 0, 0], parentFrameOrientation=list(rq))
        c.changeConstraint(constraint, maxForce=ATTACH_MAX_FORCE_N)
        self._world_changed()
        return constraint, op

    # -- attach / release ----------------------------------------------------------------------------
    def _attach(self, frame, side: str, s: _Side, obj: int, reason: str, explain: dict | None) -> Event:
        s.constraint, op = self._fix_to_palm(self.tracker.bodies[side].body, obj)
        s.held = obj
        s.fail_since = None
        if s.fsm.in_gesture:
            s.fsm.attach()
        return Event(frame.timestamp, frame.frame_id, side, "attach", obj, reason, explain,
                     {"object_position": [round(v, 6) for v in op]})

    def _release(self, frame, side: str, s: _Side, reason: str, snapback=None, explain=None) -> list[Event]:
        c = self.sim.client
        obj = s.held
        if s.constraint is not None:
            c.removeConstraint(s.constraint)
            self._world_changed()
        s.constraint = None
        s.held = None
        s.fail_since = None
        if s.fsm is not None:
            s.fsm.detach()
        ev = [Event(frame.timestamp, frame.frame_id, side, "release", obj, reason, explain)]
        if snapback is not None and s.state is not None:
            op, oq = c.getBasePositionAndOrientation(obj)
            pos, orn = apply_snapback(op, oq, snapback, s.state)
            c.resetBasePositionAndOrientation(obj, pos.tolist(), orn.tolist())
            c.resetBaseVelocity(obj, [0, 0, 0], [0, 0, 0])
            self._world_changed()
            ev.append(Event(frame.timestamp, frame.frame_id, side, "snapback", obj,
                            f"back {snapback.steps_back} frames to t={snapback.state.timestamp:.4f} s (stop: {snapback.stop})",
                            data={"steps_back": snapback.steps_back, "stop": snapback.stop,
                                  "to_t": round(snapback.state.timestamp, 6),
                                  "dP_m": [round(float(v), 6) for v in snapback.dP],
                                  "object_position": [round(float(v), 6) for v in pos]}))
        return ev

    # -- programmatic control ------------------------------------------------------------------------
    def force_attach(self, side: str, obj: int, frame: Frame | None = None) -> Event:
        """Attach ``obj`` to ``side``'s palm now, without the rules (e.g. a scripted task start)."""
        if obj not in self.objects:
            raise ValueError(f"object {obj} is not registered")
        body = self.tracker.bodies.get(side)
        if body is None:
            raise ValueError(f"no tracked {side} hand")
        s = self.sides.setdefault(side, _Side())
        if s.held is not None:
            self._release(frame or Frame(self.sim.time_s), side, s, "forced re-attach")
        fr = frame or Frame(self.sim.time_s)
        e = self._attach(fr, side, s, obj, "forced", None)
        self.events.append(e)
        self.events_total += 1
        return e

    def force_release(self, side: str, frame: Frame | None = None) -> list[Event]:
        """Release whatever ``side`` holds, now (no snapback)."""
        s = self.sides.get(side)
        if s is None or s.held is None:
            return []
        ev = self._release(frame or Frame(self.sim.time_s), side, s, "forced")
        self.events.extend(ev)
        self.events_total += len(ev)
        return ev
