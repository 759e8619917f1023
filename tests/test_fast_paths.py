"""The per-frame plain-float paths give the same values, bit for bit, as the numpy expressions they replace."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vgrasp.contacts import (FingerContacts, _aggregate_one, _from_groups, aggregate_by_finger,
                             finger_contacts_from_pybullet)
from vgrasp.engine import GraspEngine
from vgrasp.filters import _exceeds
from vgrasp.gestures.grab import GestureStep, GraspFSM, HandState, _hand_values
from vgrasp.hand import default_hand
from vgrasp.hand.model import clip_floats
from vgrasp.operators.scripted import POWER_GRASP, TOP_GRASP_PALM2WORLD
from vgrasp.rules import ObjectProps
from vgrasp.sim.hand_body import HandBody
from vgrasp.tracking import HandTracker


def _bits(a) -> list:
    """Values with their sign of zero and NaN-ness, for exact comparison."""
    return [("nan",) if x != x else (x, math.copysign(1.0, x)) for x in np.ravel(a).tolist()]


# -- HandBody: clamping and targets ---------------------------------------------------------------
@pytest.fixture
def body(sim):
    return HandBody(sim, default_hand("right"), (0.0, 0.0, 0.5), TOP_GRASP_PALM2WORLD)


def _edge_angles(model, rng) -> np.ndarray:
    lim = model.limits
    lo, hi = lim[..., 0], lim[..., 1]
    choices = [lo, hi, np.nextafter(lo, -np.inf), np.nextafter(lo, np.inf), np.nextafter(hi, np.inf),
               np.nextafter(hi, -np.inf), np.zeros((5, 4)), -np.zeros((5, 4)), np.full((5, 4), np.nan),
               np.full((5, 4), np.inf), np.full((5, 4), -np.inf), rng.uniform(-3, 3, (5, 4))]
    pick = rng.integers(0, len(choices), (5, 4))
    return np.choose(pick, choices)


def test_clamp_equals_model_clamp_at_the_limits_signed_zeros_nan_and_inf(body):
    rng = np.random.default_rng(3)
    for _ in range(300):
        a = _edge_angles(body.model, rng)
        assert _bits(body.model.clamp_list(a)) == _bits(body.model.clamp(a))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=20, max_size=20))
def test_clamp_equals_model_clamp_property(body, values):
    a = np.array(values).reshape(5, 4)  # (clamp_list is pure: one body serves every example)
    assert _bits(body.model.clamp_list(a)) == _bits(body.model.clamp(a))


def test_clamp_rule_is_np_clip_also_at_zero_limits():
    """np.clip's tie and signed-zero rule (limits of ±0 do not occur in the shipped hands)."""
    lo = np.array([0.0, -0.0, -1.0, -1.0] * 5).reshape(5, 4)
    hi = np.array([1.0, 1.0, 0.0, -0.0] * 5).reshape(5, 4)
    rng = np.random.default_rng(9)
    zeros = [0.0, -0.0, 1.0, -1.0, 2.0, float("nan"), float("inf"), -float("inf")]
    for _ in range(300):
        a = rng.choice(zeros, size=(5, 4))
        got = clip_floats(a.ravel().tolist(), lo.ravel().tolist(), hi.ravel().tolist())
        assert _bits(got) == _bits(np.clip(a, lo, hi))


def test_clamp_of_other_shapes_broadcasts_like_model_clamp(body):
    a = np.array([0.1, 2.0, -2.0, 0.5])  # one finger's angles for all five
    assert _bits(body.model.clamp_list(a)) == _bits(body.model.clamp(a))
    with pytest.raises(ValueError):
        body.model.clamp_list(np.zeros(20))


def test_targets_are_the_driven_pose_and_the_clamped_angles(body):
    q = POWER_GRASP * 3.0  # beyond the upper limits
    pos = np.array([0.01, -0.02, 0.45])
    body.drive(pos, TOP_GRASP_PALM2WORLD, q)
    assert body.target_position.tolist() == pos.tolist()
    assert body.target_angles.shape == (5, 4)
    assert _bits(body.target_angles) == _bits(body.model.clamp(q))
    body.drive(pos + 0.01, TOP_GRASP_PALM2WORLD, np.zeros((5, 4)))  # a new drive replaces the arrays
    assert body.target_position.tolist() == (pos + 0.01).tolist()
    assert _bits(body.target_angles) == _bits(body.model.clamp(np.zeros((5, 4))))


def test_joint_rate_share_of_the_speed_is_kept_between_joint_reads(sim, body):
    sim.step(2)
    for _ in range(8):
        assert body.check() is None
    sim.client.resetJointState(body.body, 5, 0.0, 600.0)  # 600 rad/s · 0.2 m = 120 m/s at a fingertip
    faults = [body.check() for _ in range(8)]  # the joints are read on two of these checks
    first = faults.index("speed_cap")  # from the first joint read on, until the next one and beyond
    assert first < 4 and faults[first:] == ["speed_cap"] * (8 - first)
    body.recover("speed_cap")
    sim.step(2)
    assert [body.check() for _ in range(4)] == [None] * 4


# -- filters: the velocity-cutoff verdict ---------------------------------------------------------
def _numpy_v(hist: list, k: int, p: list) -> float:
    """The numpy expression the filter used to evaluate (eq 5)."""
    h = np.array(hist[:k], dtype=float)
    pa = np.array(p, dtype=float)
    d = pa - (h.sum(axis=0) + pa) / (k + 1)
    return math.sqrt(float(d @ d))


def test_cutoff_verdict_equals_numpy_also_at_the_boundary():
    rng = np.random.default_rng(5)
    for _ in range(3000):
        k = int(rng.integers(1, 5))
        scale = rng.choice([0.001, 0.03, 0.3])
        hist = (rng.normal(scale=scale, size=(4, 3)) + rng.normal(size=3)).tolist()
        p = (np.array(hist[0]) + rng.normal(scale=scale, size=3)).tolist()
        v = _numpy_v(hist, k, p)
        # the boundary itself (numpy's own V as the cutoff, and one ulp either side) and random cutoffs
        for cutoff in (v, math.nextafter(v, math.inf), math.nextafter(v, 0.0), float(rng.uniform(0, 2 * v))):
            if cutoff > 0:
                assert _exceeds(hist, k, p, cutoff) == (v >= cutoff), (hist, k, p, cutoff)


# -- contacts: aggregation and the lazily built arrays --------------------------------------------
def _aggregate_reference(pts, nrms, frcs):
    """The per-coordinate weighted sums as the module wrote them before (generator per coordinate)."""
    total = sum(frcs)
    ws = [f / total for f in frcs] if total > 0 else [1.0 / len(pts)] * len(pts)
    p = [sum(w * q[i] for w, q in zip(ws, pts)) for i in range(3)]
    n = [sum(w * q[i] for w, q in zip(ws, nrms)) for i in range(3)]
    return p, n


def test_weighted_means_equal_the_generator_sums():
    rng = np.random.default_rng(7)
    for _ in range(500):
        k = int(rng.integers(2, 7))
        pts = rng.normal(size=(k, 3)).tolist()
        nrms = (rng.normal(size=(k, 3)) + [0, 0, 3]).tolist()
        frcs = (rng.uniform(0, 5, k) * (rng.uniform(size=k) > 0.2)).tolist()
        p, n, total = _aggregate_one(pts, nrms, frcs)
        p_ref, n_ref = _aggregate_reference(pts, nrms, frcs)
        ln = math.sqrt(n_ref[0] ** 2 + n_ref[1] ** 2 + n_ref[2] ** 2)
        assert p == p_ref
        assert n == [n_ref[0] / ln, n_ref[1] / ln, n_ref[2] / ln]
        assert total == sum(frcs)


def test_finger_contacts_arrays_match_their_lists_and_the_checked_class():
    groups = {0: ([[0.0, 0.01, 0.02]], [[0.0, 0.0, 1.0]], [1.5]),
              2: ([[0.1, 0.0, 0.0], [0.1, 0.02, 0.0]], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [1.0, 3.0]),
              5: ([[0.0, 0.0, -0.01]], [[0.0, 0.0, -1.0]], [2.0])}
    fc = _from_groups(groups, 4)
    assert isinstance(fc, FingerContacts)
    codes, pts, nrms, frcs = fc.as_lists
    checked = FingerContacts(codes, pts, nrms, frcs, fc.palm, 4)
    for name in ("fingers", "points", "normals", "forces"):
        got, want = getattr(fc, name), getattr(checked, name)
        assert got.dtype == want.dtype and got.shape == want.shape and got.tolist() == want.tolist()
        assert getattr(fc, name) is got  # built once
    assert fc.names == ("thumb", "middle") and len(fc) == 2 and fc.n_points == 4
    empty = _from_groups({}, 0)
    assert empty.points.shape == (0, 3) and empty.forces.shape == (0,) and empty.fingers.dtype == np.int64


def test_pybullet_read_out_equals_the_two_step_path():
    rng = np.random.default_rng(11)
    link_map = {-1: ("palm", None), **{4 * i + b: (f, str(b)) for i, f in enumerate(
        ("thumb", "index", "middle", "ring", "pinky")) for b in range(4)}}
    for _ in range(100):
        pts = []
        for _ in range(int(rng.integers(0, 12))):
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            hand_is_a = rng.uniform() < 0.7
            a, b = (1, 7) if hand_is_a else (7, 1)
            pts.append((0, a, b, int(rng.integers(-1, 20)), int(rng.integers(-1, 20)),
                        tuple(rng.normal(size=3).tolist()), tuple(rng.normal(size=3).tolist()),
                        tuple(n.tolist()), 0.001, float(rng.uniform(-0.1, 4.0)), 0.0, (1.0, 0, 0), 0.0, (0, 1.0, 0)))
        from vgrasp.contacts import contacts_from_pybullet

        fast = finger_contacts_from_pybullet(pts, 7, link_map, 1)
        slow = aggregate_by_finger(contacts_from_pybullet(pts, 7, link_map, 1))
        assert fast.as_lists[0] == slow.as_lists[0]
        np.testing.assert_allclose(fast.points, slow.points, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fast.normals, slow.normals, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fast.forces, slow.forces, rtol=0, atol=1e-15)


# -- the FSM's records ------------------------------------------------------------------------------
def test_fsm_records_equal_the_generated_constructors():
    fsm = GraspFSM(0.04)
    rng = np.random.default_rng(2)
    for i, g in enumerate(np.concatenate([np.linspace(0.12, 0.02, 20), np.linspace(0.02, 0.12, 20)])):
        gs = fsm.update_values(0.01 * (i + 1), g, g * 0.9, rng.normal(size=3), np.array([0.0, 0.0, 0.0, 1.0]))
        h = fsm.last_state
        assert h is fsm.history[len(fsm.history) - 1]
        twin = HandState(h.timestamp, h.grab_value, h.pinch_value, h.grab_slope, h.pinch_slope, h.position, h.rotation)
        assert vars(twin) == vars(h)
        step = GestureStep(gs.timestamp, gs.state, gs.gesture, gs.grab_value, gs.pinch_value, gs.grab_slope,
                           gs.pinch_slope, gs.grab_on, gs.pinch_on, gs.entered, gs.left, gs.was_attached,
                           gs.released_gesture, gs.snapback)
        assert vars(step) == vars(gs)
        assert gs.gesture == fsm.gesture
    with pytest.raises(Exception):
        gs.left = True  # still frozen


def test_hand_values_equal_the_vectorised_eqs():
    from vgrasp.gestures.grab import gesture_values
    from vgrasp.leap.frame import HandFrame

    rng = np.random.default_rng(4)
    for _ in range(50):
        joints = rng.normal(scale=0.05, size=(5, 4, 3))
        palm = rng.normal(scale=0.05, size=3)
        h = HandFrame(side="right", hand_id=1, palm_position=palm, palm_normal=(0, 0, -1.0),
                      palm_direction=(0, 1.0, 0), palm_velocity=(0, 0, 0.0), joints=joints)
        gc, gp = _hand_values(h)
        vc, vp = gesture_values(joints, palm)
        assert gc == pytest.approx(float(vc), rel=1e-14) and gp == pytest.approx(float(vp), rel=1e-14)


# -- the engine's read-out of a held object ---------------------------------------------------------
def test_held_object_read_out_equals_the_full_read_out(sim):
    """The engine asks PyBullet for the held object's points only: the same record as filtering all of them."""
    from vgrasp.bench import BALL_FRICTION, BALL_MASS, demo_scene
    from vgrasp.operators.scripted import ReachGrasp, reach_grasp_frames

    model = default_hand("right")
    scene = demo_scene(sim)
    box = sim.add_box((0.02, 0.02, 0.02), (0.08, 0.05, 0.77), mass=0.05)  # a second registered object
    tracker = HandTracker(sim, lambda h: model, sides=("right",))
    engine = GraspEngine(tracker)
    engine.register_object(scene["ball"], ObjectProps(mass=BALL_MASS, friction=BALL_FRICTION))
    engine.register_object(box, ObjectProps(mass=0.05, friction=0.6))
    compared = 0
    for fr in reach_grasp_frames(model, ReachGrasp(rate_hz=110.0)):
        tracker.step(fr)
        engine.step(fr)
        body = tracker.bodies["right"]
        for obj in (scene["ball"], box):
            full = engine.contacts("right").get(obj)
            held = engine._held_contacts(body, obj)
            if full is None:
                assert held.n_points == 0 and held.as_lists == ([], [], [], [])
            else:
                compared += 1
                assert held.as_lists == full.as_lists and held.n_points == full.n_points
                assert (held.palm is None) == (full.palm is None)
    assert compared > 20
    assert any(e.kind == "attach" for e in engine.events)
