"""Physics ground truth: a good grasp holds, a bad one does not, outcomes do not depend on history."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from vgrasp.geometry.candidates import CandidateConfig, CandidateGenerator, GraspCandidate
from vgrasp.hand import default_hand
from vgrasp.objects import ObjectGeometry, resolve_object, spec_for_mesh
from vgrasp.hand.pads import PadConfig, pad_points
from vgrasp.units import FINGERS
from vgrasp.validate import TruthProtocol, TruthResult, TruthWorld
from vgrasp.validate.physics_truth import OBJECT_POSITION

MODEL = default_hand("right")


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    """A light 4 cm cube (default material: ABS, 67 g) and its candidate generator (the closing sampler
    only: these tests pick hand-checked candidates of it by index)."""
    path = tmp_path_factory.mktemp("cube") / "cube4.obj"
    trimesh.creation.box((0.04, 0.04, 0.04)).export(path)
    spec = spec_for_mesh(path)
    geom = ObjectGeometry.from_spec(spec)
    return spec, CandidateGenerator(geom, MODEL, CandidateConfig(placed_fraction=0.0), seed=0)


@pytest.fixture(scope="module")
def world():
    w = TruthWorld(MODEL, TruthProtocol(squeeze="motors"))
    yield w
    w.close()


def _tripod(gen) -> GraspCandidate:
    """Candidate 6 of seed 0: thumb and middle on opposite side faces, the index under the cube."""
    c = gen.candidate(6)
    fc = gen.contacts.finger_contacts(c.angles, c.palm_position, c.palm2world)
    assert fc.names == ("thumb", "index", "middle")
    assert fc.normals[0] @ fc.normals[2] < -0.99  # thumb opposes the middle finger
    np.testing.assert_allclose(fc.normals[1], [0, 0, -1], atol=1e-9)  # the index is below
    return c


@pytest.mark.slow
def test_thumb_against_two_fingers_with_high_friction_holds(cube, world):
    spec, gen = cube
    res = world.run(spec, _tripod(gen), friction=1.0)
    assert res.stable and not res.dropped and res.failed_phase is None
    assert res.max_displacement_m <= 0.01
    assert set(res.fingers) >= {"thumb", "index"}
    assert all(f > 0 for f in res.finger_forces_n)
    assert res.steps == TruthProtocol().total_steps + TruthProtocol().steps(TruthProtocol().settle_s)


def test_the_same_grasp_without_friction_slips(cube, world):
    spec, gen = cube
    res = world.run(spec, _tripod(gen), friction=0.02)
    assert not res.stable
    assert res.failed_phase == "hold"
    assert res.max_displacement_m > 0.01


def test_one_finger_touching_does_not_hold(cube, world):
    spec, gen = cube
    c = _tripod(gen)
    q = np.array(c.angles)
    q[[0, 1, 3, 4]] = gen.synergy.q_open[[0, 1, 3, 4]]
    one = GraspCandidate(c.object, c.index, c.palm_position, c.palm2world, q, [0.0, 0.0, c.closure[2], 0.0, 0.0])
    fc = gen.contacts.finger_contacts(one.angles, one.palm_position, one.palm2world)
    assert fc.names == ("middle",)
    res = world.run(spec, one, friction=1.0)
    assert not res.stable and res.failed_phase == "hold"


@pytest.mark.slow
def test_outcome_does_not_depend_on_what_ran_before(cube, world):
    spec, gen = cube
    c = _tripod(gen)
    first = world.run(spec, c, friction=0.6)
    world.run(spec, gen.candidate(2), friction=0.6)
    world.run(spec, c, friction=0.02)
    again = world.run(spec, c, friction=0.6)
    fresh = TruthWorld(MODEL, TruthProtocol(squeeze="motors"))
    try:
        other = fresh.run(spec, c, friction=0.6)
    finally:
        fresh.close()
    assert first == again == other
    assert TruthResult.from_dict(first.to_dict()) == first


def test_protocol_validation():
    with pytest.raises(ValueError, match="axes"):
        TruthProtocol(axes="xw")
    with pytest.raises(ValueError, match="solver_iterations"):
        TruthProtocol(solver_iterations=0)
    with pytest.raises(ValueError, match="unknown protocol keys"):
        TruthProtocol.from_dict({"hold": 1})
    with pytest.raises(ValueError, match="rotation_limit_deg"):
        TruthProtocol(rotation_limit_deg=0)


def test_bad_friction_is_refused(cube, world):
    spec, gen = cube
    with pytest.raises(ValueError, match="friction"):
        world.run(spec, _tripod(gen), friction=float("nan"))


# -- the pad squeeze (squeeze = "pads"): a rigid hand whose touching fingertips press 5 N each ------------
@pytest.fixture(scope="module")
def pad_world():
    w = TruthWorld(MODEL)  # the default squeeze: pads
    yield w
    w.close()


def _pinch(gen) -> GraspCandidate:
    """Candidate 37 of seed 0: thumb and index only, both distal links touching (their pads press)."""
    c = gen.candidate(37)
    fc = gen.contacts.finger_contacts(c.angles, c.palm_position, c.palm2world)
    assert fc.names == ("thumb", "index")
    return c


def test_pads_press_their_commanded_force_where_the_fingers_touch(cube, pad_world):
    spec, gen = cube
    res = pad_world.run(spec, _pinch(gen), friction=1.0)
    assert res.pad_fingers == ("thumb", "index")
    np.testing.assert_allclose(res.pad_forces_n, TruthProtocol().squeeze_n, rtol=0.005)
    assert res.stable and res.failed_phase is None


def test_the_pad_pinch_slips_without_friction(cube, pad_world):
    spec, gen = cube
    res = pad_world.run(spec, _pinch(gen), friction=0.05)
    assert not res.stable and res.failed_phase == "hold"


@pytest.mark.slow
def test_a_pad_outcome_does_not_depend_on_what_ran_before(cube, pad_world):
    spec, gen = cube
    c = _pinch(gen)
    first = pad_world.run(spec, c, friction=0.6)
    pad_world.run(spec, _tripod(gen), friction=0.6)
    again = pad_world.run(spec, c, friction=0.6)
    assert first == again
    assert TruthResult.from_dict(first.to_dict()) == first
    assert first.to_dict()["pad_forces_n"] == list(first.pad_forces_n)


def test_squeeze_mode_is_validated():
    with pytest.raises(ValueError, match="squeeze"):
        TruthProtocol(squeeze="hands")
    with pytest.raises(ValueError, match="squeeze_n"):
        TruthProtocol(squeeze_n=0)
    with pytest.raises(ValueError, match=r"squeeze_n must be in \(0, 30\] N"):  # the pads' measured limit
        TruthProtocol(squeeze_n=31)


def _skin(world) -> bool:
    """Whether the world's hand was loaded with its URDF's visual shapes (skin-coloured palm)."""
    rgba = world.sim.client.getVisualShapeData(world.hand.body)[0][7]
    return rgba[:3] != (1.0, 1.0, 1.0)


@pytest.mark.parametrize("squeeze", ["pads", "motors"])
def test_the_hand_without_visual_shapes_gives_the_same_outcome(cube, squeeze):
    """Unobserved runs load the hand without visual shapes (faster); the physics must not notice."""
    spec, gen = cube
    cands = [_pinch(gen), _tripod(gen)]
    results = {}
    for visuals in (False, True):
        w = TruthWorld(MODEL, TruthProtocol(squeeze=squeeze), hand_visuals=visuals)
        try:
            results[visuals] = [w.run(spec, c, friction=0.6) for c in cands]
            assert _skin(w) == visuals
        finally:
            w.close()
    assert results[False] == results[True]
    assert [r.to_dict() for r in results[False]] == [r.to_dict() for r in results[True]]


def test_an_observed_world_loads_the_hand_with_visual_shapes(cube):
    spec, gen = cube
    w = TruthWorld(MODEL)
    try:
        w.run(spec, _pinch(gen), friction=0.6)
        assert not _skin(w)
        with w.sim.observe(lambda tick: None):
            w.run(spec, _pinch(gen), friction=0.6)
        assert _skin(w)
    finally:
        w.close()


def test_a_placed_candidates_pads_press_where_synthesis_put_them():
    """The truth's pads are synthesis's pads (one definition, vgrasp.hand.pads): a placed finger's
    pad is loaded at the candidate's (s, roll), not where the rigid hand happens to touch."""
    spec = resolve_object("sphere")
    gen = CandidateGenerator(ObjectGeometry.from_spec(spec), MODEL, CandidateConfig(placed_fraction=1.0), seed=0)
    c = next(x for x in (gen.candidate(i) for i in range(8)) if x is not None and x.source == "placed")
    has = np.flatnonzero(~np.isnan(c.pads[:, 0]))
    w = TruthWorld(MODEL)
    try:
        origin = np.asarray(OBJECT_POSITION)
        hand, on = w._pad_scene(spec, 0.6, origin + c.palm_position, c.palm2world, c.angles, c.pads)
        assert set(has.tolist()) <= set(on)
        placed = PadConfig.placed(np.where(~np.isnan(c.pads[:, 0]), c.pads[:, 0], 0.5), np.nan_to_num(c.pads[:, 1]))
        pts, normals = pad_points(MODEL, c.angles, pads=placed)
        radii = np.array([f.radius for f in MODEL.fingers])
        centres = origin + c.palm_position + (pts - radii[:, None] * normals) @ c.palm2world.T
        for f in has.tolist():
            link = hand.pad_joints[f]
            got = np.asarray(w.sim.client.getLinkState(hand.body, link, computeForwardKinematics=1)[4])
            np.testing.assert_allclose(got, centres[f], atol=1e-6)
        res = w.run(spec, c, friction=0.6)
        assert {FINGERS[f] for f in has.tolist()} <= set(res.pad_fingers)
        forces = dict(zip(res.pad_fingers, res.pad_forces_n))
        for f in has.tolist():
            assert forces[FINGERS[f]] == pytest.approx(TruthProtocol().squeeze_n, rel=0.2)
    finally:
        w.close()


def test_soft_pads_resist_the_turn_that_point_pads_let_through():
    """Candidate 32 of the sphere (seed 0, the study's): a thumb–index pinch off the centre of mass.
    With point pads it swings about the pinch line and leaves the 1 cm tolerance; with soft-finger
    pads ((2/3)·μ·N·a about each normal) it holds, turned by under 1° (docs/physics_truth.md)."""
    from vgrasp.validate.physics_truth import PAD_SPINNING_M
    from vgrasp.validate.pipeline import Pipeline

    out = {}
    for torsion in ("point", "soft"):
        pipe = Pipeline(protocol=TruthProtocol(pad_torsion=torsion), seed=0)
        try:
            out[torsion] = pipe.run_index("sphere", 32)["truth"]["material"]
            hand = pipe.world.hand
            spins = [pipe.world.sim.client.getDynamicsInfo(hand.body, j)[7] for j in hand.pad_joints]
            assert spins == pytest.approx([PAD_SPINNING_M if torsion == "soft" else 0.0] * 5)
        finally:
            pipe.close()
    assert out["point"]["pad_fingers"] == out["soft"]["pad_fingers"] == ["thumb", "index"]
    assert not out["point"]["stable"] and out["point"]["max_rotation_deg"] > 30
    assert out["soft"]["stable"] and out["soft"]["max_rotation_deg"] < 1
    assert TruthProtocol().pad_torsion == "soft"
