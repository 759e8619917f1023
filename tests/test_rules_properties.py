"""Property tests: the verdict is invariant to a rigid motion of the whole case, to the order of the
contacts and to splitting a finger's contact into several points with the same total force; the
vectorised multi-setting evaluator equals the scalar one."""
import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from vgrasp.config import PAD_CONTACT_RADIUS_M, GraspConfig, friction_angle_deg
from vgrasp.contacts import ContactSet, aggregate_by_finger
from vgrasp.rules import (CandidateBatch, ObjectProps, SettingsGrid, disturbance_force, evaluate, evaluate_configs,
                          evaluate_settings)

AXES = np.concatenate([np.eye(3), -np.eye(3)])


def random_case(seed: int, axis_normals: bool):
    """A raw contact set: 1–5 fingers (+ maybe the palm), 1–3 points each, unit normals, forces known
    or unknown per finger; mass and disturbance."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 6))
    fingers = rng.choice(5, size=k, replace=False).tolist()
    if rng.random() < 0.3:
        fingers.append(5)  # palm
    pts, nrm, frc, el = [], [], [], []
    for f in fingers:
        known = rng.random() < 0.6
        for _ in range(int(rng.integers(1, 4))):
            if axis_normals:
                n = AXES[rng.integers(6)]
            else:
                n = rng.normal(size=3)
                n /= np.linalg.norm(n)
            pts.append(rng.uniform(-0.05, 0.05, 3))
            nrm.append(n)
            frc.append(rng.uniform(0.0, 8.0) if known else np.nan)
            el.append(f)
    mass = float(rng.uniform(0.01, 1.5))
    dist = np.array(disturbance_force(mass)) + rng.normal(scale=2.0, size=3) * (rng.random() < 0.5)
    return ContactSet(np.array(pts), np.array(nrm), np.array(frc), np.array(el)), mass, dist


def config_from(seed: int) -> GraspConfig:
    rng = np.random.default_rng(seed + 1)
    return GraspConfig(
        angle_deg=float(rng.choice([90.0, rng.uniform(30, 170)])),
        pairing=str(rng.choice(["all-pairs", "opposition"])),
        friction=float(rng.uniform(0.0, 1.2)),
        finger_force=float(rng.uniform(0.5, 10.0)),
        collinear_area=float(rng.choice([1e-5, 1e-4])),
    )


def degenerate(cs) -> bool:
    """A finger whose contact normals (nearly) cancel has no defined normal: excluded from the
    invariance properties (see aggregate_by_finger)."""
    for code in np.unique(cs.elements):
        m = cs.elements == code
        f = cs.forces[m]
        w = np.ones(m.sum()) if np.isnan(f).all() or f.sum() == 0 else f / f.sum()
        if np.linalg.norm(w @ cs.normals[m]) < 1e-3:
            return True
    return False


def verdict(cs, mass, dist, cfg):
    e = evaluate(cs, ObjectProps(mass), cfg, disturbance=dist)
    return (e.grasped, e.rule1.passed, e.rule2.passed, e.anti_disturbance.passed)


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), axis_normals=st.booleans())
def test_verdict_invariant_to_rigid_motion(seed, axis_normals):
    cs, mass, dist = random_case(seed, axis_normals)
    assume(not degenerate(cs))
    cfg = config_from(seed)
    rng = np.random.default_rng(seed + 2)
    r = random_rotation(rng)
    t = rng.uniform(-2, 2, 3)
    moved = ContactSet(cs.points @ r.T + t, cs.normals @ r.T, cs.forces, cs.elements)
    assert verdict(cs, mass, dist, cfg) == verdict(moved, mass, r @ dist, cfg)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), axis_normals=st.booleans())
def test_verdict_invariant_to_contact_order(seed, axis_normals):
    cs, mass, dist = random_case(seed, axis_normals)
    assume(not degenerate(cs))
    cfg = config_from(seed)
    p = np.random.default_rng(seed + 3).permutation(len(cs))
    shuffled = ContactSet(cs.points[p], cs.normals[p], cs.forces[p], cs.elements[p])
    assert verdict(cs, mass, dist, cfg) == verdict(shuffled, mass, dist, cfg)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), parts=st.integers(2, 5))
def test_verdict_invariant_to_splitting_a_finger_contact(seed, parts):
    cs, mass, dist = random_case(seed, False)
    assume(not degenerate(cs))
    cfg = config_from(seed)
    rng = np.random.default_rng(seed + 4)
    agg = aggregate_by_finger(cs)
    if len(agg) == 0:
        return
    # one contact per finger (the aggregate) vs. one finger split into `parts` points with the same
    # normal, the same total force and the same force-weighted (or plain, if unknown) mean position
    i = int(rng.integers(len(agg)))
    f = agg.forces[i]
    w = rng.uniform(0.1, 1.0, parts)
    w /= w.sum()
    if np.isnan(f):
        w = np.full(parts, 1.0 / parts)
    off = rng.normal(scale=0.01, size=(parts, 3))
    off -= (w @ off)[None, :]  # weighted mean offset zero
    pts, nrm, frc, el = [], [], [], []
    for j in range(len(agg)):
        if j == i:
            pts += list(agg.points[j] + off)
            nrm += [agg.normals[j]] * parts
            frc += list(np.full(parts, np.nan) if np.isnan(f) else w * f)
            el += [int(agg.fingers[j])] * parts
        else:
            pts.append(agg.points[j])
            nrm.append(agg.normals[j])
            frc.append(agg.forces[j])
            el.append(int(agg.fingers[j]))
    whole = ContactSet(agg.points, agg.normals, agg.forces, agg.fingers)
    split = ContactSet(np.array(pts), np.array(nrm), np.array(frc), np.array(el))
    assert verdict(whole, mass, dist, cfg) == verdict(split, mass, dist, cfg)


@pytest.mark.slow
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_vectorised_settings_equal_scalar_evaluate(seed):
    rng = np.random.default_rng(seed)
    cands, masses, dists = [], [], []
    for c in range(40):
        cs, mass, dist = random_case(int(rng.integers(2**32)), bool(rng.random() < 0.3))
        cands.append(aggregate_by_finger(cs))
        masses.append(mass)
        dists.append(dist)
    n = 30
    mode = rng.random(n)  # < 0.3 friction, > 0.7 coulomb, else fixed
    grid = SettingsGrid(
        np.where(rng.random(n) < 0.3, 90.0, rng.uniform(20, 175, n)),
        rng.random(n) < 0.5,
        rng.uniform(0, 1.2, n),
        rng.uniform(0.5, 10, n),
        mode < 0.3,
        mode > 0.7,
    )
    batch = CandidateBatch.from_finger_contacts(cands, np.array(dists))
    out = evaluate_settings(batch, grid, collinear_area=1e-5)
    for c, fc in enumerate(cands):
        for s in range(n):
            st_ = grid.setting(s)
            cfg = GraspConfig(angle_deg=st_["angle_deg"], pairing=st_["pairing"], friction=st_["friction"],
                              finger_force=st_["finger_force"], angle_mode=st_["angle_mode"])
            e = evaluate(fc, ObjectProps(masses[c]), cfg, disturbance=dists[c])
            assert out.rule1[c] == e.rule1.passed
            assert out.rule2[c, s] == bool(e.rule2.passed)
            assert out.grasped[c, s] == e.grasped
            if e.anti_disturbance.resist_n is not None:
                assert np.isclose(out.resist_n[c, s], e.anti_disturbance.resist_n, rtol=1e-9, atol=1e-12)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_vectorised_torque_rule_equals_scalar(seed):
    """The torque rule (docs/rules.md, "The torque rule") on every candidate × setting: random contact
    sets (forces known or NaN), object coms or none (NaN row = the contacts' mean), μ, finger forces,
    pad radii and swings — the verdicts equal :func:`evaluate`'s, the torque and capacity its record's."""
    rng = np.random.default_rng(seed)
    cands, masses, dists, coms = [], [], [], []
    for c in range(25):
        cs, mass, dist = random_case(int(rng.integers(2**32)), bool(rng.random() < 0.3))
        cands.append(aggregate_by_finger(cs))
        masses.append(mass)
        dists.append(dist)
        coms.append(rng.uniform(-0.06, 0.06, 3) if rng.random() < 0.7 else np.full(3, np.nan))
    n = 16
    grid = SettingsGrid(rng.uniform(20, 120, n), rng.random(n) < 0.5, rng.uniform(0, 1.2, n), rng.uniform(0.5, 10, n),
                        False, False, rng.random(n) < 0.8, rng.uniform(0.001, 0.03, n),
                        np.where(rng.random(n) < 0.4, 0.0, rng.uniform(0, 0.03, n)))
    batch = CandidateBatch.from_finger_contacts(cands, np.array(dists), np.array(coms))
    out = evaluate_settings(batch, grid)
    for c, fc in enumerate(cands):
        com = None if np.isnan(coms[c]).any() else tuple(coms[c])
        for s in range(n):
            cfg = GraspConfig(**{k: v for k, v in grid.setting(s).items()})
            e = evaluate(fc, ObjectProps(masses[c], com=com), cfg, disturbance=dists[c])
            assert out.grasped[c, s] == e.grasped and out.anti_disturbance[c, s] == bool(e.anti_disturbance.passed)
            judged = e.torque is not None and e.torque.passed is not None
            assert out.torque[c, s] == (judged and e.torque.passed)
            if judged:
                assert np.isclose(out.torque_nm[c], e.torque.torque_nm, rtol=1e-12, atol=1e-15)
                assert np.isclose(out.torque_resist_nm[c, s], e.torque.resist_nm, rtol=1e-12, atol=1e-15)


def test_torque_off_settings_reproduce_the_plain_grid():
    rng = np.random.default_rng(7)
    cands, dists, coms = [], [], []
    for c in range(60):
        cs, mass, dist = random_case(int(rng.integers(2**32)), False)
        cands.append(aggregate_by_finger(cs))
        dists.append(dist)
        coms.append(rng.uniform(-0.06, 0.06, 3))
    batch = CandidateBatch.from_finger_contacts(cands, np.array(dists), np.array(coms))
    axes = ([60, 120], ["all-pairs", "opposition"], [0.3, 0.9], [2.0, 10.0])
    plain = SettingsGrid.product(*axes, angle_modes=("fixed", "coulomb"))
    both = SettingsGrid.product(*axes, angle_modes=("fixed", "coulomb"), torques=(False, True),
                                torque_pad_radii_m=(0.005, 0.01), torque_swings_m=(0.0, 0.01))
    assert len(both) == 5 * len(plain) and int(both.torque.sum()) == 4 * len(plain)  # torque off once, not ×4
    off = ~both.torque
    for name in ("angle_deg", "opposition", "friction", "finger_force", "by_friction", "widest_friction"):
        assert np.array_equal(getattr(both, name)[off], getattr(plain, name))
    assert np.all(both.torque_pad_radius_m[off] == PAD_CONTACT_RADIUS_M) and np.all(both.torque_swing_m[off] == 0)
    v0, v1 = evaluate_settings(batch, plain), evaluate_settings(batch, both)
    assert np.array_equal(v1.grasped[:, off], v0.grasped) and not v0.torque.any()
    assert np.array_equal(v1.anti_disturbance[:, off], v0.anti_disturbance)
    # the torque rule only removes grasps, and here it removes some
    assert not (v1.grasped & ~v1.anti_disturbance).any() and (v1.anti_disturbance & ~v1.grasped).any()
    # one config per setting gives the same verdicts; the wrench LP is still refused by name
    cfgs = [GraspConfig(**both.setting(i)) for i in range(0, len(both), 7)]
    assert np.array_equal(evaluate_configs(batch, cfgs).grasped, v1.grasped[:, ::7])
    with pytest.raises(ValueError, match="wrench"):
        SettingsGrid.from_configs([GraspConfig(wrench=True)])


def test_settings_grid_product():
    g = SettingsGrid.product([60, 90], ["all-pairs", "opposition"], [0.3, 0.6, 0.9], [5.0])
    assert len(g) == 12 and g.setting(0) == {"angle_deg": 60.0, "pairing": "all-pairs", "friction": 0.3,
                                             "finger_force": 5.0, "angle_mode": "fixed", "torque": False,
                                             "torque_pad_radius_m": PAD_CONTACT_RADIUS_M, "torque_swing_m": 0.0}
    assert int(g.opposition.sum()) == 6
    m = SettingsGrid.product([60, 90], ["opposition"], [0.3, 1.0], [5.0], angle_modes=("fixed", "friction"))
    assert len(m) == 8 and int(m.by_friction.sum()) == 4
    assert np.allclose(m.threshold_deg()[m.by_friction], [180 - 2 * np.degrees(np.arctan(0.3)), 90.0] * 2)
    assert np.array_equal(m.threshold_deg()[~m.by_friction], [60, 60, 90, 90])


def test_friction_angle_known_values():
    assert friction_angle_deg(1.0) == 90.0
    assert friction_angle_deg(0.0) == 180.0
    assert abs(friction_angle_deg(np.tan(np.radians(20.0))) - 140.0) < 1e-9
    assert np.allclose(friction_angle_deg(np.array([0.0, 1.0])), [180.0, 90.0])


def _opposed_pads(lean_deg: float):
    """Thumb and index pads on the two faces of a wedge whose faces lean by ``lean_deg`` (normals
    ±x tilted toward +z), the squeeze along x: Coulomb says it holds iff tan(lean) < μ."""
    b = np.radians(lean_deg)
    pts = np.array([[-0.02, 0, 0], [0.02, 0, 0]])
    nrm = np.array([[-np.cos(b), 0, np.sin(b)], [np.cos(b), 0, np.sin(b)]])
    return ContactSet(pts, nrm, np.array([5.0, 5.0]), np.array([0, 1]))


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(lean=st.floats(1.0, 80.0), mu=st.floats(0.02, 5.0), pairing=st.sampled_from(["all-pairs", "opposition"]))
def test_friction_mode_is_the_coulomb_wedge_boundary(lean, mu, pairing):
    """Friction mode: Rule 2 on two opposed pads passes exactly when the faces lean less than the
    friction angle atan μ (the wedge test), whatever the fixed angle_deg says."""
    assume(abs(np.degrees(np.arctan(mu)) - lean) > 1e-6)
    cfg = GraspConfig(angle_mode="friction", angle_deg=170.0, pairing=pairing, friction=mu)
    e = evaluate(_opposed_pads(lean), ObjectProps(0.1), cfg, disturbance=(0.0, 0.0, 0.0))
    assert e.rule2.passed == (np.tan(np.radians(lean)) < mu)
    assert e.rule2.angle_mode == "friction" and e.rule2.friction == mu
    assert abs(e.rule2.angle_deg - friction_angle_deg(mu)) < 1e-12
    # the object's own μ wins over the config's, as for the anti-disturbance rule
    own = evaluate(_opposed_pads(lean), ObjectProps(0.1, friction=mu), GraspConfig(angle_mode="friction"),
                   disturbance=(0.0, 0.0, 0.0))
    assert own.rule2.passed == e.rule2.passed


def test_friction_mode_per_material():
    cfg = GraspConfig(angle_deg=90.0, friction=0.5, angle_mode="fixed",
                      materials={"rubber": {"angle_mode": "friction", "friction": 1.2}, "steel": {"friction": 0.2}})
    assert cfg.material_angle_mode("rubber") == "friction" and cfg.material_angle_mode("steel") == "fixed"
    assert cfg.rule2_angle_deg("rubber") == friction_angle_deg(1.2)
    assert cfg.rule2_angle_deg("steel") == 90.0 and cfg.rule2_angle_deg(None) == 90.0
    lean = 45.0  # tan 45° = 1: held at μ 1.2, not at a fixed 90° threshold
    pads = _opposed_pads(lean)
    assert evaluate(pads, ObjectProps(0.1, material="rubber"), cfg, disturbance=(0, 0, 0)).rule2.passed
    assert not evaluate(pads, ObjectProps(0.1, material="steel"), cfg, disturbance=(0, 0, 0)).rule2.passed
    assert cfg.for_material("rubber").angle_mode == "friction"
    # a command-line override of the mode wins over the material's
    assert cfg.override(angle_mode="fixed").material_angle_mode("rubber") == "fixed"
    assert cfg.to_dict()["materials"]["rubber"] == {"friction": 1.2, "angle_mode": "friction"}
    ex = evaluate(pads, ObjectProps(0.1, material="rubber"), cfg, disturbance=(0, 0, 0))
    assert ex.rule2.to_dict()["angle_mode"] == "friction" and "θ_crit" in ex.reasons[1]


def test_angle_mode_refused_by_name():
    import pytest

    with pytest.raises(ValueError, match="angle_mode must be one of"):
        GraspConfig(angle_mode="wedge")
    with pytest.raises(ValueError, match=r"\[materials.x\] angle_mode must be one of"):
        GraspConfig(materials={"x": {"angle_mode": "nope"}})
    with pytest.raises(ValueError, match="angle_mode must be one of"):
        SettingsGrid.product([90], ["all-pairs"], [0.5], [5.0], angle_modes=("nope",))


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(lean=st.floats(1.0, 80.0), mu=st.floats(0.02, 5.0), pairing=st.sampled_from(["all-pairs", "opposition"]))
def test_coulomb_mode_is_the_wedge_boundary_on_a_pinch(lean, mu, pairing):
    # two pads: the widest pair is the pair, so "coulomb" refuses exactly where Coulomb says the
    # squeeze pushes the wedge out (tan lean > μ), whatever the fixed θ lets through
    assume(abs(np.degrees(np.arctan(mu)) - lean) > 1e-6)
    cfg = GraspConfig(angle_mode="coulomb", angle_deg=10.0, pairing=pairing, friction=mu)
    e = evaluate(_opposed_pads(lean), ObjectProps(0.1), cfg, disturbance=(0.0, 0.0, 0.0))
    assert e.rule2.passed == (np.tan(np.radians(lean)) < mu)
    assert e.rule2.angle_mode == "coulomb" and e.rule2.angle_deg == 10.0
    assert abs(e.rule2.coulomb_angle_deg - friction_angle_deg(mu)) < 1e-12
    assert abs(e.rule2.widest_angle_deg - (180.0 - 2 * lean)) < 1e-6


def test_coulomb_mode_judges_the_widest_pair_and_says_so():
    # thumb against index (160° apart: a 10° lean) and a middle finger 90° from both: opposition at
    # 80° passes in fixed mode; coulomb also needs the widest pair (thumb–index) beyond θ_crit(μ)
    b = np.radians(10.0)
    pts = np.array([[-0.02, 0, 0], [0.02, 0, 0], [0, 0.02, 0]])
    nrm = np.array([[-np.cos(b), 0, np.sin(b)], [np.cos(b), 0, np.sin(b)], [0, 1.0, 0]])
    cs = ContactSet(pts, nrm, np.array([5.0, 5.0, 5.0]), np.array([0, 1, 2]))
    held = evaluate(cs, ObjectProps(0.1, friction=0.5), GraspConfig(angle_deg=80.0))  # tan 10° < 0.5
    assert held.rule2.passed and "widest pair (160.0°) beyond θ_crit" in held.reasons[1]
    slips = evaluate(cs, ObjectProps(0.1, friction=0.1), GraspConfig(angle_deg=80.0))  # tan 10° > 0.1
    assert not slips.rule2.passed and slips.rule2.weakest == ("thumb", "index")
    assert "push the object out" in slips.reasons[1] and "thumb–index" in slips.reasons[1]
    assert evaluate(cs, ObjectProps(0.1, friction=0.1), GraspConfig(angle_deg=80.0, angle_mode="fixed")).rule2.passed
    d = slips.rule2.to_dict()
    assert d["angle_mode"] == "coulomb" and d["widest_angle_deg"] == pytest.approx(160.0)
    assert d["coulomb_angle_deg"] == pytest.approx(friction_angle_deg(0.1))


def test_settings_grid_coulomb_mode():
    m = SettingsGrid.product([90], ["opposition"], [0.3], [5.0], angle_modes=("fixed", "friction", "coulomb"))
    assert [m.setting(i)["angle_mode"] for i in range(3)] == ["fixed", "friction", "coulomb"]
    assert m.widest_friction.tolist() == [False, False, True] and m.by_friction.tolist() == [False, True, False]
    with pytest.raises(ValueError, match="either"):
        SettingsGrid([90.0], [True], [0.5], [5.0], [True], [True])
