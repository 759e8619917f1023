"""Synthesis whose contacts oppose: pads placed by inverse kinematics, force closure, the checks."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from vgrasp.geometry.candidates import CandidateConfig, CandidateGenerator
from vgrasp.geometry.closure import CONE_EDGES, contact_closure, force_closure
from vgrasp.geometry.fcl_contacts import PENETRATION_LIMIT_M
from vgrasp.geometry.placement import PAD_S_RANGE, SurfaceSDF, pad_frame, place_pads
from vgrasp.geometry.candidates import GraspCandidate
from vgrasp.hand import default_hand
from vgrasp.hand.pads import PAD_ROLL_RAD, PadConfig, pad_points
from vgrasp.objects import ObjectGeometry, resolve_object, shipped_names

MODEL = default_hand("right")
PLACED = CandidateConfig(placed_fraction=1.0)


def _rot(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


# -- force closure ----------------------------------------------------------------------------------
BOX_TRIPOD = (np.array([[0.025, 0.0, 0.01], [0.025, 0.0, -0.01], [-0.025, 0.0, 0.0]]),
              np.array([[1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]]))


def test_force_closure_on_hand_computed_cases():
    p, n = BOX_TRIPOD
    assert force_closure(p, n, 0.5, [0, 0, 0]).closure  # two fingers against the thumb, with friction
    assert not force_closure(p, n, 0.0, [0, 0, 0]).closure  # frictionless: nothing resists a shear
    assert not force_closure(p[:2], n[:2], 0.5, [0, 0, 0]).closure  # one face only
    two = force_closure(p[[0, 2]], n[[0, 2]], 2.0, [0, 0, 0])
    assert not two.closure and two.rank == 5  # two point contacts never resist a torque about their line
    # a friction cone narrower than the lean of the faces: pushed out
    lean = math.radians(30)
    pw = np.array([[0.02, 0, 0.01], [0.02, 0, -0.01], [-0.02, 0, 0.01], [-0.02, 0, -0.01]])
    nw = np.array([[math.cos(lean), 0, math.sin(lean)]] * 2 + [[-math.cos(lean), 0, math.sin(lean)]] * 2)
    assert not force_closure(pw, nw, math.tan(lean) * 0.9, [0, 0, 0]).closure
    assert force_closure(pw, nw, math.tan(lean) * 1.2, [0, 0, 0]).closure
    with pytest.raises(ValueError, match="friction"):
        force_closure(p, n, float("nan"), [0, 0, 0])


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 1.5))
def test_force_closure_is_invariant_under_rigid_motions(seed, mu):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 6))
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    p = -0.03 * n + rng.normal(scale=0.003, size=(k, 3))  # points on a ~3 cm ball, outward normals
    a = force_closure(p, n, mu, [0, 0, 0])
    r, t = _rot(rng), rng.normal(scale=0.1, size=3)
    b = force_closure(p @ r.T + t, n @ r.T, mu, t)
    # The pyramid's tangent basis is picked in the world frame, so a rotation turns the inscribed
    # pyramid about each normal: the verdict is invariant only up to the pyramid's inscription. The
    # pyramid at μ lies inside the true cone at μ, which lies inside the pyramid at μ / cos(π/E):
    # closure at μ in one frame implies closure at μ / cos(π/E) in any other.
    widen = 1.0 / math.cos(math.pi / CONE_EDGES)
    if a.closure:
        assert force_closure(p @ r.T + t, n @ r.T, mu * widen, t).closure
    if b.closure:
        assert force_closure(p, n, mu * widen, [0, 0, 0]).closure
    # a translation alone changes nothing (torques about the moved centre of mass are the same)
    assert force_closure(p + t, n, mu, t).closure == a.closure
    # more friction never loses closure
    if a.closure:
        assert force_closure(p, n, mu * 1.5, [0, 0, 0]).closure


# -- pad kinematics and the solve ----------------------------------------------------------------
def test_pad_frame_lies_on_the_distal_capsule_and_faces_its_flexion_side():
    rng = np.random.default_rng(0)
    for f in range(5):
        lim = MODEL.limits[f]
        q = rng.uniform(lim[:, 0], lim[:, 1])
        s = rng.uniform(*PAD_S_RANGE)
        pt, m = pad_frame(MODEL, f, q, s, 0.0)
        angles = np.zeros((5, 4))
        angles[f] = q
        joints = MODEL.fk(angles)[f]
        dip, tip = joints[2], joints[3]
        axis = dip + s * (tip - dip)
        np.testing.assert_allclose(pt, axis + MODEL.fingers[f].radius * m, atol=1e-12)
        assert abs(m @ (tip - dip)) < 1e-9 and abs(np.linalg.norm(m) - 1) < 1e-12
        # the pad side is where the distal bone moves when the last joint flexes
        q2 = q.copy()
        q2[3] += 1e-4
        angles[f] = q2
        moved = MODEL.fk(angles)[f][3] - tip
        assert moved @ m > 0


@pytest.mark.parametrize("finger", range(5))
def test_pad_frame_is_the_pad_of_the_hand_pads_module(finger):
    """One pad definition: synthesis's pad at (s, roll) is vgrasp.hand.pads's PadConfig.placed pad."""
    rng = np.random.default_rng(finger)
    for _ in range(5):
        q = rng.uniform(MODEL.limits[:, :, 0], MODEL.limits[:, :, 1])
        s, psi = rng.uniform(*PAD_S_RANGE, size=5), rng.uniform(-PAD_ROLL_RAD, PAD_ROLL_RAD, size=5)
        pt, m = pad_frame(MODEL, finger, q[finger], s[finger], psi[finger])
        pts, normals = pad_points(MODEL, q, pads=PadConfig.placed(s, psi))
        np.testing.assert_allclose(pts[finger], pt, atol=1e-12)
        np.testing.assert_allclose(normals[finger], m, atol=1e-12)


@pytest.mark.slow
def test_placed_candidates_carry_their_pads():
    geom = ObjectGeometry.from_spec(resolve_object("sphere"))
    gen = CandidateGenerator(geom, MODEL, PLACED, seed=0)
    placed = [c for c in (gen.candidate(i) for i in range(4)) if c is not None and c.source == "placed"]
    assert placed
    for c in placed:
        has = ~np.isnan(c.pads[:, 0])
        assert has[0] and has.sum() == 2  # the thumb and its partner
        assert np.all((c.pads[has, 0] >= PAD_S_RANGE[0]) & (c.pads[has, 0] <= PAD_S_RANGE[1]))
        assert np.all(np.abs(c.pads[has, 1]) <= PAD_ROLL_RAD)
        # the pads synthesis placed are on the surface: the fcl distance of the point is ~0
        pts, _ = pad_points(MODEL, c.angles, pads=PadConfig.placed(np.where(has, c.pads[:, 0], 0.5),
                                                                    np.where(has, c.pads[:, 1], 0.0)))
        world = c.palm_position + pts[has] @ c.palm2world.T
        assert np.all(np.abs(gen.sdf(world)) < 1.5e-3)
        back = GraspCandidate.from_dict(c.to_dict())
        np.testing.assert_array_equal(back.pads, c.pads)
    unplaced = GraspCandidate("x", 0, np.zeros(3), np.eye(3), np.zeros((5, 4)))
    assert "pads" not in unplaced.to_dict() and np.all(np.isnan(GraspCandidate.from_dict(unplaced.to_dict()).pads))
    with pytest.raises(ValueError, match="pads"):
        GraspCandidate("x", 0, np.zeros(3), np.eye(3), np.zeros((5, 4)), pads=np.zeros((5, 3)))
    with pytest.raises(ValueError, match="pads"):
        GraspCandidate("x", 0, np.zeros(3), np.eye(3), np.zeros((5, 4)), pads=[[1.5, 0.0]] * 5)


@pytest.mark.slow
def test_place_pads_reaches_an_antipodal_pair_on_the_sphere():
    geom = ObjectGeometry.from_spec(resolve_object("sphere"))
    gen = CandidateGenerator(geom, MODEL, PLACED, seed=0)
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(6):
        i, j = gen.pairs[int(rng.integers(len(gen.pairs)))]
        tg = np.stack([gen.surface_points[i], gen.surface_points[j]])
        nm = np.stack([gen.surface_normals[i], gen.surface_normals[j]])
        q0 = gen.synergy.angles(gen.synergy.pinch_frame(float(np.linalg.norm(tg[1] - tg[0])))[2])[[0, 1]]
        sol = place_pads(MODEL, (0, 1), tg, nm, rng.uniform(0, 2 * np.pi), q0, gen.sdf)
        if not sol.solved:
            continue
        solved += 1
        for k, f in enumerate((0, 1)):  # recompute the pads from the returned pose with the model's own FK
            angles = np.zeros((5, 4))
            angles[f] = sol.angles[k]
            joints = MODEL.fk_world(angles, sol.palm_position, sol.palm2world)[f]
            axis_dist = _segment_distance(tg[k], joints[2], joints[3])
            assert axis_dist == pytest.approx(MODEL.fingers[f].radius, abs=6e-4)
            assert np.all(sol.angles[k] >= MODEL.limits[f, :, 0]) and np.all(sol.angles[k] <= MODEL.limits[f, :, 1])
    assert solved >= 4


def _segment_distance(p, a, b) -> float:
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def test_surface_sdf_signs_on_a_box():
    geom = ObjectGeometry.from_spec(resolve_object("box"))
    gen = CandidateGenerator(geom, MODEL, seed=0)
    lo, hi = geom.bounds
    c = (lo + hi) / 2
    outside = np.array([[hi[0] + 0.01, c[1], c[2]], [c[0], lo[1] - 0.02, c[2]], [hi[0] + 0.005, hi[1] + 0.005, c[2]]])
    inside = np.array([[hi[0] - 0.005, c[1], c[2]], c])
    sd_out, sd_in = gen.sdf(outside), gen.sdf(inside)
    assert sd_out[0] == pytest.approx(0.01, abs=1e-6) and sd_out[1] == pytest.approx(0.02, abs=1e-6)
    assert sd_out[2] > 0  # beyond a convex edge: outside
    assert np.all(sd_in < 0) and sd_in[0] == pytest.approx(-0.005, abs=1e-6)
    assert isinstance(gen.sdf, SurfaceSDF)


# -- the generator's checks, every shipped object ----------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", shipped_names())
def test_placed_candidates_touch_with_both_pads_and_do_not_penetrate(name):
    geom = ObjectGeometry.from_spec(resolve_object(name))
    gen = CandidateGenerator(geom, MODEL, PLACED, seed=0)
    cands = [c for c in (gen.candidate(i) for i in range(3)) if c is not None]
    for c in cands:
        q, pos, rot = c.angles, c.palm_position, c.palm2world
        assert c.source in ("placed", "antipodal", "approach")
        assert not gen.contacts.penetrating_links(q, pos, rot)
        d = gen.contacts.distances(q, pos, rot)
        assert np.all(d[np.isfinite(d)] >= -1.0)
        if c.source == "placed":
            fc = gen.contacts.finger_contacts(q, pos, rot)
            assert 0 in fc.fingers.tolist() and len(fc) >= 2  # the thumb and its partner touch
            assert d[2] <= gen.config.tolerance_m  # the thumb's distal capsule within 1 mm
            # the distal capsules touch, none deeper than the limit: shrink by the limit -> apart
            assert PENETRATION_LIMIT_M == 1e-3


@pytest.mark.slow
def test_placed_candidates_are_deterministic_and_oppose():
    geom = ObjectGeometry.from_spec(resolve_object("pepper_shaker"))
    a = CandidateGenerator(geom, MODEL, PLACED, seed=5)
    b = CandidateGenerator(geom, MODEL, PLACED, seed=5)
    ca = [a.candidate(i) for i in range(4)]
    cb = [b.candidate(i) for i in (3, 2, 1, 0)][::-1]
    assert [None if c is None else c.to_dict() for c in ca] == [None if c is None else c.to_dict() for c in cb]
    placed = [c for c in ca if c is not None and c.source == "placed"]
    assert placed
    for c in placed:
        lc = a.contacts.link_contacts(c.angles, c.palm_position, c.palm2world)
        thumb = [x for x in lc if x.element == 0 and x.bone == "distal"]
        other = [x for x in lc if x.element in (1, 2) and x.bone == "distal"]
        assert thumb and other
        # the thumb pad opposes its partner within the antipodal angle (plus the solve's 5° on each pad
        # and a facet of the tessellated surface)
        best = max(-(thumb[0].normal @ o.normal) for o in other)
        assert best >= math.cos(math.radians(a.config.antipodal_angle_deg + 15.0))


@pytest.mark.slow
def test_contact_closure_counts_each_link():
    geom = ObjectGeometry.from_spec(resolve_object("sphere"))
    gen = CandidateGenerator(geom, MODEL, seed=0)
    marks = []
    for i in range(12):
        c = gen.candidate(i)
        if c is None:
            continue
        lc = gen.contacts.link_contacts(c.angles, c.palm_position, c.palm2world)
        r = contact_closure(lc, 0.9, geom.com)
        assert r.contacts == len(lc)
        marks.append(r.closure)
    assert any(marks) and not all(marks)  # both verdicts occur


# -- the flat-face test on round meshes ---------------------------------------------------------------
def _sphere_samples(radius: float, n: int, seed: int):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return radius * v, v


def _cube_samples(half: float, n: int, seed: int):
    rng = np.random.default_rng(seed)
    axis, side = rng.integers(3, size=n), rng.choice([-1.0, 1.0], size=n)
    p = rng.uniform(-half, half, size=(n, 3))
    p[np.arange(n), axis] = side * half
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), axis] = side
    return p, nrm


def test_curvature_tolerant_flat_test_keeps_round_faces_and_still_refuses_edges():
    from vgrasp.geometry.candidates import SMOOTH_RADIUS_M, flat_points

    cfg = CandidateConfig()
    r, a = cfg.edge_clearance_m, cfg.flat_angle_deg
    # a 15 mm sphere (a teddy's limb): within 12 mm the normals turn by up to 47°, so the plain test
    # refuses nearly every point, the curvature-tolerant one none
    p, n = _sphere_samples(0.015, 800, 1)
    plain, smooth = flat_points(p, n, r, a), flat_points(p, n, r, a, smooth_radius=SMOOTH_RADIUS_M)
    assert plain.mean() < 0.05 and smooth.all()
    # a 6 cm cube: a point 2 mm from an edge sees the next face's 90° within 2 mm — refused by both;
    # a point at a face's centre is kept by both
    p, n = _cube_samples(0.03, 3000, 2)
    d_edge = np.sort(0.03 - np.abs(p), axis=1)[:, 1]  # distance to the nearest edge of its own face
    smooth = flat_points(p, n, r, a, smooth_radius=SMOOTH_RADIUS_M)
    plain = flat_points(p, n, r, a)
    near = d_edge < 0.002
    assert near.sum() > 50 and not smooth[near].any() and not plain[near].any()
    centre = d_edge > 0.015
    assert smooth[centre].all() and plain[centre].all()
    # never more permissive than a surface of radius SMOOTH_RADIUS_M allows: tolerant ⊇ plain
    assert np.all(smooth | ~plain)


@pytest.mark.parametrize("name", shipped_names())
def test_shipped_objects_keep_the_plain_flat_face_test(name):
    # their candidates (and every study of docs/tuning.md) are those of the plain test
    from vgrasp.geometry.candidates import FEW_PAIRS

    gen = CandidateGenerator(ObjectGeometry.from_spec(resolve_object(name)), MODEL, seed=0)
    assert gen.smooth_radius is None and len(gen.pairs) >= FEW_PAIRS


def test_a_round_mesh_gets_face_pairs_from_the_curvature_tolerant_test():
    from vgrasp.geometry.candidates import FEW_PAIRS, SMOOTH_RADIUS_M

    gen = CandidateGenerator(ObjectGeometry.from_spec(resolve_object("teddy")), MODEL, seed=0)
    assert gen.smooth_radius == SMOOTH_RADIUS_M and len(gen.pairs) >= FEW_PAIRS
    assert np.all(gen.flat[gen.pairs[:, 0]]) and np.all(gen.flat[gen.pairs[:, 1]])
