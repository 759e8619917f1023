"""The grasp engine in physics: a scripted hand closes on shipped objects (box, cylinder, sphere)."""
from __future__ import annotations

import numpy as np
import pytest

from vgrasp.config import GraspConfig
from vgrasp.engine import GraspEngine
from vgrasp.hand import default_hand
from vgrasp.leap.frame import Frame
from vgrasp.objects import load_object
from vgrasp.operators.scripted import ReachGrasp, TOP_GRASP_PALM2WORLD, reach_grasp_frames
from vgrasp.rules import ObjectProps
from vgrasp.tracking import HandTracker

#: Where the scripted power grasp closes, relative to the palm centre, in the palm frame (m): the
#: centre of the space the fingers and thumb enclose (see vgrasp.operators.scripted.POWER_GRASP).
GRASP_CENTRE_PALM = np.array([0.0, 0.040, 0.028])
#: Gap (m) between the palm surface (12 mm from its centre) and the object's top.
TOP_GAP = 0.003
#: Objects and how they stand: (name, yaw rad) — the box turned so its 50 mm side spans the fingers' curl.
OBJECTS = [("box", np.pi / 2), ("cylinder", 0.0), ("sphere", 0.0)]

OPPOSITION = GraspConfig(pairing="opposition")


def build(sim, name, yaw, script=None, config=OPPOSITION, offset=(0.0, 0.0)):
    """Table + object under the scripted grasp; returns (frames, tracker, engine, object body)."""
    model = default_hand("right")
    sc = script or ReachGrasp()
    target = np.asarray(sc.target)
    centre = target + TOP_GRASP_PALM2WORLD @ GRASP_CENTRE_PALM
    from vgrasp.objects import prepare_object, resolve_object

    spec = resolve_object(name)
    lo, hi = prepare_object(spec).bounds
    height = hi[2] - lo[2]
    top = target[2] - 0.012 - TOP_GAP
    bottom = min(top - height, centre[2] - (hi[2] - lo[2]) / 2) if name == "sphere" else top - height
    sim.add_box((0.3, 0.3, bottom / 2), (0.0, 0.1, bottom / 2))
    orn = sim.client.getQuaternionFromEuler([0, 0, yaw])
    obj = load_object(sim, spec, (centre[0] + offset[0], centre[1] + offset[1], bottom - lo[2] + 0.0005), orn)
    tracker = HandTracker(sim, lambda h: model)
    engine = GraspEngine(tracker, config)
    engine.register_object(obj.body_id, ObjectProps(mass=obj.prepared.mass, friction=spec.material.friction,
                                                    material=spec.material.name))
    return reach_grasp_frames(model, sc), tracker, engine, obj


def run(sim, frames, tracker, engine, obj, skip=None, palms=None):
    poses = {}
    events = []
    for fr in frames:
        if skip and skip[0] <= fr.timestamp < skip[1]:
            fr = Frame(fr.timestamp, fr.frame_id, ())  # the hand is not tracked
        tracker.step(fr)
        events += engine.step(fr)
        poses[round(fr.timestamp, 6)] = sim.client.getBasePositionAndOrientation(obj.body_id)
        if palms is not None:
            palms[round(fr.timestamp, 6)] = tracker.bodies["right"].palm_pose()[0]
    return events, poses


@pytest.mark.slow
@pytest.mark.parametrize("name, yaw", OBJECTS)
def test_grasp_attach_hold_lift_release_snapback(sim, name, yaw):
    frames, tracker, engine, obj = build(sim, name, yaw)
    sc = ReachGrasp()
    palms = {}
    events, poses = run(sim, frames, tracker, engine, obj, palms=palms)
    kinds = [e.kind for e in events]
    assert "attach" in kinds, (name, [(e.kind, e.reason) for e in events])
    attach = events[kinds.index("attach")]
    ex = attach.explain
    assert ex["grasped"] and ex["rule1"]["pass"] and ex["rule2"]["pass"] and ex["anti_disturbance"]["pass"]
    # attached while in the gesture state, before the lift
    assert kinds.index("gesture_enter") < kinds.index("attach")
    assert attach.t < sc.reach_s + sc.close_s + sc.hold_s
    # held through the lift: the object rose with the hand
    rel = [e for e in events if e.kind == "release"]
    assert rel and rel[0].reason == "the hand left the gesture state", [(e.kind, e.reason) for e in events]
    t0, t1 = round(attach.t, 6), round(rel[0].t, 6)
    lifted = poses[t1][0][2] - poses[t0][0][2]
    palm_lift = palms[t1][2] - palms[t0][2]
    assert palm_lift > 0.02 and abs(lifted - palm_lift) < 5e-3, (lifted, palm_lift)
    # snapback: the object goes back to its pose at the state the walk-back stopped at (within 1 mm)
    snap = events[kinds.index("snapback")]
    back_to = np.array(poses[round(snap.data["to_t"], 6)][0])
    assert np.linalg.norm(np.array(snap.data["object_position"]) - back_to) < 1e-3


@pytest.mark.slow
def test_short_tracking_gap_keeps_the_object_long_gap_releases_it(sim):
    sc = ReachGrasp()
    t_lift = sc.reach_s + sc.close_s + sc.hold_s
    frames, tracker, engine, obj = build(sim, "sphere", 0.0)
    events, _ = run(sim, frames, tracker, engine, obj, skip=(t_lift + 0.1, t_lift + 0.1 + 0.15))
    rel = [e for e in events if e.kind == "release"]
    assert [e.kind for e in events].count("attach") == 1
    assert rel and rel[0].reason == "the hand left the gesture state"
    assert any(e.kind == "tracking_lost" for e in events)


@pytest.mark.slow
def test_long_tracking_gap_releases(sim):
    sc = ReachGrasp()
    t_lift = sc.reach_s + sc.close_s + sc.hold_s
    frames, tracker, engine, obj = build(sim, "sphere", 0.0)
    events, _ = run(sim, frames, tracker, engine, obj, skip=(t_lift + 0.1, t_lift + 0.1 + 0.5))
    rel = [e for e in events if e.kind == "release"]
    assert rel and rel[0].reason.startswith("tracking lost")


@pytest.mark.slow
def test_no_attach_when_the_rules_fail(sim):
    """The hand closes beside the object: only the little-finger side touches it, in the gesture
    state — the rules refuse and nothing is attached."""
    frames, tracker, engine, obj = build(sim, "sphere", 0.0, offset=(0.075, 0.0))
    events, _ = run(sim, frames, tracker, engine, obj)
    kinds = [e.kind for e in events]
    assert "gesture_enter" in kinds and "attach" not in kinds
    touched = engine.last_explain.get("right")
    assert touched is not None and not touched.grasped


def test_force_attach_and_release(sim):
    frames, tracker, engine, obj = build(sim, "sphere", 0.0)
    tracker.step(frames[0])
    engine.step(frames[0])
    e = engine.force_attach("right", obj.body_id)
    assert e.kind == "attach" and engine.held("right") == obj.body_id
    assert engine.force_release("right")[0].kind == "release"
    assert engine.held("right") is None
    assert engine.events_total == len(engine.events) == 2


def test_a_bounded_engine_keeps_its_latest_events_and_counts_all(sim):
    frames, tracker, unbounded, obj = build(sim, "sphere", 0.0)
    engine = GraspEngine(tracker, OPPOSITION, max_events=2)
    engine.register_object(obj.body_id, unbounded.objects[obj.body_id])
    tracker.step(frames[0])
    engine.step(frames[0])
    kept = [engine.force_attach("right", obj.body_id), *engine.force_release("right"),
            engine.force_attach("right", obj.body_id)]
    assert engine.events_total == 3 and list(engine.events) == kept[-2:]
    for bad in (0, -1, 2.5, "3", True):
        with pytest.raises(ValueError, match="max_events"):
            GraspEngine(tracker, max_events=bad)


def test_the_engine_gives_the_torque_rule_the_bodys_centre_of_mass(sim):
    """With the torque rule (or the LP) on and no com registered, the engine judges moments about the
    body's centre of mass, not the mean contact position: a thumb-index pinch 18 mm beside it (the by-hand
    case of docs/rules.md, limit 17.0 mm) is refused; about the mean contact position (on the pinch
    axis) it would have no torque to resist."""
    from vgrasp.contacts import FingerContacts

    obj = load_object(sim, "box", (0.1, 0.2, 0.3))
    com = np.asarray(sim.client.getBasePositionAndOrientation(obj.body_id)[0])
    engine = GraspEngine(HandTracker(sim, lambda h: default_hand("right")),
                         GraspConfig(torque=True, torque_pad_radius_m=0.005))
    engine.register_object(obj.body_id, ObjectProps(mass=0.1, friction=0.5))
    x = np.array([1.0, 0.0, 0.0])
    pts = [com + [-0.02, -0.018, 0.0], com + [0.02, -0.018, 0.0]]
    contacts = FingerContacts.from_fingers(["thumb", "index"], pts, [-x, x], [5.0, 5.0])
    ex = engine.evaluate("right", obj.body_id, contacts)
    assert ex.torque.com_given and ex.torque.torque_nm == pytest.approx(0.1 * 9.81 * 0.018, rel=1e-3)
    assert not ex.grasped
    plain = GraspEngine(engine.tracker, GraspConfig())  # the default: no torque rule, the pinch held
    plain.register_object(obj.body_id, ObjectProps(mass=0.1, friction=0.5))
    ex = plain.evaluate("right", obj.body_id, contacts)
    assert ex.torque is None and ex.grasped
