"""The per-frame code: plain-float arithmetic checked against the formulas it evaluates, and the engine's read-out."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vgrasp.contacts import _aggregate_one
from vgrasp.engine import GraspEngine
from vgrasp.filters import _exceeds
from vgrasp.gestures.grab import _hand_values
from vgrasp.hand import default_hand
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


@pytest.mark.slow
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
        _, gn = _hand_values(h, nearest=True)
        _, vn = gesture_values(joints, palm, "nearest")
        assert gn == pytest.approx(float(vn), rel=1e-14) and gn <= gp


# -- the engine's read-out of a held object ---------------------------------------------------------
@pytest.mark.slow
def test_held_object_read_out_equals_the_full_read_out(sim):
    """The engine asks PyBullet for the held object's points only: the same record as filtering all of them."""
    from vgrasp.sim.demo_scene import BALL_FRICTION, BALL_MASS, demo_scene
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
