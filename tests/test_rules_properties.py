"""Property tests: the verdict is invariant to a rigid motion of the whole case, to the order of the
contacts and to splitting a finger's contact into several points with the same total force; the
vectorised multi-setting evaluator equals the scalar one."""
import numpy as np
from hypothesis import assume, given, settings, strategies as st

from vgrasp.config import GraspConfig
from vgrasp.contacts import ContactSet, aggregate_by_finger
from vgrasp.rules import CandidateBatch, ObjectProps, SettingsGrid, disturbance_force, evaluate, evaluate_settings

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


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), axis_normals=st.booleans())
def test_verdict_invariant_to_contact_order(seed, axis_normals):
    cs, mass, dist = random_case(seed, axis_normals)
    assume(not degenerate(cs))
    cfg = config_from(seed)
    p = np.random.default_rng(seed + 3).permutation(len(cs))
    shuffled = ContactSet(cs.points[p], cs.normals[p], cs.forces[p], cs.elements[p])
    assert verdict(cs, mass, dist, cfg) == verdict(shuffled, mass, dist, cfg)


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
    grid = SettingsGrid(
        np.where(rng.random(n) < 0.3, 90.0, rng.uniform(20, 175, n)),
        rng.random(n) < 0.5,
        rng.uniform(0, 1.2, n),
        rng.uniform(0.5, 10, n),
    )
    batch = CandidateBatch.from_finger_contacts(cands, np.array(dists))
    out = evaluate_settings(batch, grid, collinear_area=1e-5)
    for c, fc in enumerate(cands):
        for s in range(n):
            st_ = grid.setting(s)
            cfg = GraspConfig(angle_deg=st_["angle_deg"], pairing=st_["pairing"], friction=st_["friction"],
                              finger_force=st_["finger_force"])
            e = evaluate(fc, ObjectProps(masses[c]), cfg, disturbance=dists[c])
            assert out.rule1[c] == e.rule1.passed
            assert out.rule2[c, s] == bool(e.rule2.passed)
            assert out.grasped[c, s] == e.grasped
            if e.anti_disturbance.resist_n is not None:
                assert np.isclose(out.resist_n[c, s], e.anti_disturbance.resist_n, rtol=1e-9, atol=1e-12)


def test_settings_grid_product():
    g = SettingsGrid.product([60, 90], ["all-pairs", "opposition"], [0.3, 0.6, 0.9], [5.0])
    assert len(g) == 12 and g.setting(0) == {"angle_deg": 60.0, "pairing": "all-pairs", "friction": 0.3, "finger_force": 5.0}
    assert int(g.opposition.sum()) == 6
