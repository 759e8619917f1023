"""The grasp rules on hand-computed cases (docs/rules.md)."""
import math

import numpy as np
import pytest

from vgrasp.config import GraspConfig
from vgrasp.contacts import Contact, FingerContacts
from vgrasp.rules import (
    ObjectProps,
    anti_disturbance,
    disturbance_force,
    evaluate,
    rule1,
    rule2,
    torque_rule,
    wrench_check,
)
from vgrasp.units import GRAVITY

X, Y, Z = np.eye(3)


def fc(names, points, normals, forces=None):
    return FingerContacts.from_fingers(names, points, normals, forces)


def test_two_finger_antipodal_pinch_passes_with_numbers_by_hand():
    c = fc(["thumb", "index"], [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X], [5.0, 5.0])
    e = evaluate(c, ObjectProps(0.1, friction=0.5))
    assert e.grasped and e.rule1.via == "thumb"
    assert e.rule2.min_angle_deg == pytest.approx(180.0)
    # gravity is perpendicular to both inward normals: phi = 90°, r_i = f μ sin 90° = 2.5 N each
    assert e.anti_disturbance.resist_n == pytest.approx(5.0)
    assert e.anti_disturbance.disturbance_n == pytest.approx(0.1 * GRAVITY)
    assert e.anti_disturbance.per_finger_n == pytest.approx((2.5, 2.5))


def test_same_side_contacts_fail_rule2_and_skip_anti_disturbance():
    c = fc(["thumb", "index"], [[0.02, -0.01, 0], [0.02, 0.01, 0]], [X, X])
    e = evaluate(c, ObjectProps(0.1))
    assert e.rule1.passed and e.rule2.passed is False and not e.grasped
    assert e.rule2.min_angle_deg == pytest.approx(0.0, abs=1e-6)
    assert e.anti_disturbance.passed is None and e.anti_disturbance.resist_n is None
    assert any("not judged" in r for r in e.reasons)


def test_three_collinear_fingers_without_thumb_fail_rule1():
    pts = [[0, 0.02, 0], [0.01, 0.02, 0], [0.02, 0.02, 0]]
    r = rule1([1, 2, 3], pts, 1e-5)
    assert not r.passed and r.via is None and r.max_triangle_area_m2 == pytest.approx(0.0, abs=1e-20)
    e = evaluate(fc(["index", "middle", "ring"], pts, [Y, Y, Y]), ObjectProps(0.1))
    assert e.rule1.passed is False and e.rule2.passed is None and e.anti_disturbance.passed is None


def test_rule1_triangle_area_threshold_by_hand():
    # right triangle with legs 10 mm and 3 mm: area 1.5e-5 m² > 1e-5, but < 2e-5
    pts = [[0, 0, 0], [0.01, 0, 0], [0, 0.003, 0]]
    assert rule1([1, 2, 3], pts, 1e-5).via == "triangle"
    assert rule1([1, 2, 3], pts, 1e-5).max_triangle_area_m2 == pytest.approx(1.5e-5)
    assert not rule1([1, 2, 3], pts, 2e-5).passed
    assert not rule1([1, 2], pts[:2]).passed  # two fingers without the thumb
    assert not rule1([0], pts[:1]).passed  # the thumb alone
    assert rule1([0, 4], pts[:2]).passed


def test_rule2_strict_threshold_and_pairings():
    # three normals: thumb opposes index and middle, index and middle are 60° apart
    n = [[-1, 0, 0], [math.cos(math.radians(30)), math.sin(math.radians(30)), 0],
         [math.cos(math.radians(30)), -math.sin(math.radians(30)), 0]]
    allp = rule2([0, 1, 2], n, 90.0, "all-pairs")
    opp = rule2([0, 1, 2], n, 90.0, "opposition")
    assert not allp.passed and allp.min_angle_deg == pytest.approx(60.0)
    assert set(allp.weakest) == {"index", "middle"}
    assert opp.passed and opp.min_angle_deg == pytest.approx(150.0)
    # exactly 90° is not > 90°
    assert not rule2([0, 1], [[1, 0, 0], [0, 1, 0]], 90.0).passed
    assert rule2([0, 1], [[1, 0, 0], [0, 1, 0]], 89.9).passed
    # opposition: a finger with no partner beyond θ fails
    n2 = [[-1, 0, 0], [1, 0, 0], [0, 0, 1]]
    r = rule2([0, 1, 2], n2, 90.0, "opposition")
    assert not r.passed and r.weakest == ("middle",) and r.min_angle_deg == pytest.approx(90.0)
    assert r.pair_angles_deg == pytest.approx((180.0, 90.0, 90.0))


def test_friction_cone_numbers_by_hand():
    # one finger under the object pushing up (outward normal -z, inward +z), gravity down:
    # d = +z, phi = 0, r = f. A finger on a 45° slope: phi = 45°, r = f (cos45 + μ sin45).
    fe = (0.0, 0.0, -2.0)
    r = anti_disturbance([[0, 0, -1]], [3.0], 0.4, fe)
    assert r.passed and r.resist_n == pytest.approx(3.0)
    s = math.sqrt(0.5)
    r = anti_disturbance([[s, 0, -s]], [2.0], 0.4, fe)
    assert r.resist_n == pytest.approx(2.0 * (s + 0.4 * s))


def test_friction_cone_edges_of_the_rule():
    fe = (0.0, 0.0, -2.0)
    s = math.sqrt(0.5)
    r = anti_disturbance([[s, 0, -s]], [2.0], 0.4, fe)
    assert r.resist_n == pytest.approx(2.0 * 1.4 * s)  # 1.9799 N
    assert not r.passed
    # a finger on top pushing down resists nothing (clamped at 0, not negative)
    r = anti_disturbance([[0, 0, 1], [0, 0, -1]], [5.0, 1.0], 0.5, fe)
    assert r.per_finger_n == pytest.approx((0.0, 1.0)) and not r.passed
    # zero disturbance: nothing to resist
    assert anti_disturbance([[1, 0, 0]], [1.0], 0.5, (0, 0, 0)).passed


def test_disturbance_model_gravity_and_hand_acceleration():
    cfg = GraspConfig()
    assert disturbance_force(2.0, cfg) == pytest.approx((0, 0, -2 * GRAVITY))
    # a hand accelerating upward at 1 m/s² adds the inertial force −m·a (down)
    assert disturbance_force(2.0, cfg, (0, 0, 1.0)) == pytest.approx((0, 0, -2 * GRAVITY - 2.0))
    assert disturbance_force(2.0, GraspConfig(hand_acceleration=False), (0, 0, 1.0)) == pytest.approx((0, 0, -2 * GRAVITY))
    assert disturbance_force(2.0, GraspConfig(gravity=False)) == (0.0, 0.0, 0.0)


def test_unknown_forces_take_finger_force_and_object_friction_overrides():
    c = fc(["thumb", "index"], [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X])
    e = evaluate(c, ObjectProps(0.5), GraspConfig(finger_force=3.0, friction=0.5))
    assert e.anti_disturbance.forces_n == (3.0, 3.0) and e.anti_disturbance.resist_n == pytest.approx(3.0)
    assert not e.grasped  # 3 N < 4.905 N
    e = evaluate(c, ObjectProps(0.5, friction=1.0), GraspConfig(finger_force=3.0, friction=0.5))
    assert e.anti_disturbance.friction == 1.0 and e.grasped


def test_material_overrides_theta_and_mu():
    cfg = GraspConfig(materials={"rubber": {"angle_deg": 170.0, "friction": 1.2}})
    n = [[-1, 0, 0], [math.cos(math.radians(15)), math.sin(math.radians(15)), 0]]  # 165° apart
    c = fc(["thumb", "index"], [[-0.02, 0, 0], [0.02, 0, 0]], n)
    assert evaluate(c, ObjectProps(0.1), cfg).grasped
    e = evaluate(c, ObjectProps(0.1, material="rubber"), cfg)
    assert e.rule2.angle_deg == 170.0 and not e.grasped
    assert e.anti_disturbance.friction == 1.2


def test_palm_is_never_a_finger():
    cs = [Contact([0, 0, 0.03], [0, 0, 1], 5.0, "palm"), Contact([-0.02, 0, 0], [-1, 0, 0], 5.0, "thumb")]
    e = evaluate(cs, ObjectProps(0.1))
    assert e.fingers == ("thumb",) and e.palm_contact and not e.rule1.passed
    assert any("palm" in r for r in e.reasons)


def test_explain_to_dict_has_the_contract_keys():
    c = fc(["thumb", "index"], [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X])
    d = evaluate(c, ObjectProps(0.1)).to_dict()
    assert d["rule1"]["pass"] is True and d["rule2"]["pass"] is True
    assert {"pass", "resist_n", "disturbance_n"} <= set(d["anti_disturbance"])
    assert isinstance(d["reasons"], list) and len(d["reasons"]) == 3
    d = evaluate(fc(["index"], [[0, 0, 0]], [X]), ObjectProps(0.1)).to_dict()
    assert d["rule2"]["pass"] is None and d["rule2"]["min_angle_deg"] is None
    assert d["anti_disturbance"]["pass"] is None and d["anti_disturbance"]["resist_n"] is None


def test_wrench_check_is_stricter_than_the_friction_cone_rule():
    # antipodal pinch through the centre of mass: both pass
    c = fc(["thumb", "index"], [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X], [5.0, 5.0])
    cfg = GraspConfig(wrench=True)
    e = evaluate(c, ObjectProps(0.1, friction=0.5, com=(0, 0, 0)), cfg)
    full = 2 * 5.0 * 0.5 / (0.1 * GRAVITY)  # two full friction cones against the weight
    assert e.grasped and e.wrench.passed
    # the 8-edge inscribed pyramid keeps between cos(π/8) and all of the cone's reach
    assert full * math.cos(math.pi / 8) - 1e-6 <= e.wrench.margin <= full + 1e-6
    # the same pinch 5 cm away from the centre of mass: point contacts cannot resist the torque about
    # the contact axis (no torsional friction) -> the cone-sum rule passes, the wrench LP fails
    e = evaluate(c, ObjectProps(0.1, friction=0.5, com=(0, 0.05, 0)), cfg)
    assert e.anti_disturbance.passed and not e.wrench.passed and not e.grasped
    assert any("wrench check failed" in r for r in e.reasons)


def test_wrench_check_bounds_normal_forces():
    # a finger under the object, 1 N available vs 2 N weight at the contact point: fails; 3 N passes
    r = wrench_check([[0, 0, -0.01]], [[0, 0, -1]], [1.0], 0.5, (0, 0, -2.0), (0, 0, 0))
    assert not r.passed and r.margin == pytest.approx(0.5, rel=1e-6)
    r = wrench_check([[0, 0, -0.01]], [[0, 0, -1]], [3.0], 0.5, (0, 0, -2.0), (0, 0, 0))
    assert r.passed and r.margin == pytest.approx(1.5, rel=1e-6)


@pytest.mark.parametrize("offset_m, passes", [(0.015, True), (0.025, False)])
def test_soft_finger_torsion_resists_the_torque_about_the_pinch_axis_by_hand(offset_m, passes):
    # a pinch along x with the centre of mass e off the contact axis: the weight's torque about the
    # axis is m·g·e; two soft fingers resist up to γ·(f₁ + f₂) about their normals (μ 1, so friction
    # is not the limit): margin = 2·γ·f / (m·g·e), γ 2 mm, f 5 N, m 0.1 kg -> the critical e is 20.4 mm
    m, f, gamma = 0.1, 5.0, 0.002
    pts, nrm = [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X]
    w = (0.0, 0.0, -m * GRAVITY)
    soft = wrench_check(pts, nrm, [f, f], 1.0, w, (0, offset_m, 0), torsion_m=gamma)
    assert soft.margin == pytest.approx(2 * gamma * f / (m * GRAVITY * offset_m), rel=1e-6)
    assert soft.passed is passes and soft.torsion_m == gamma
    point = wrench_check(pts, nrm, [f, f], 1.0, w, (0, offset_m, 0))
    assert not point.passed and point.margin == pytest.approx(0.0, abs=1e-9)
    e = evaluate(fc(["thumb", "index"], pts, nrm, [f, f]), ObjectProps(m, friction=1.0, com=(0, offset_m, 0)),
                 GraspConfig(wrench=True, wrench_torsion_m=gamma))
    assert e.grasped is passes and e.to_dict()["wrench"]["torsion_m"] == gamma
    assert any("soft fingers, torsion ≤ 2 mm" in r for r in e.reasons)
    with pytest.raises(ValueError, match="torsion_m"):
        wrench_check(pts, nrm, [f, f], 1.0, w, (0, 0, 0), torsion_m=-1.0)


@pytest.mark.parametrize("offset_m", [0.016, 0.018])
def test_the_torque_rule_is_the_soft_finger_pinch_limit_by_hand(offset_m):
    # a pinch along x, centre of mass e off the axis: the weight's torque m·g·e against the two pads'
    # torsion 2·(2/3)·μ·f·a: μ 0.5, f 5 N, a 5 mm -> 16.67 N·mm, m 0.1 kg -> the critical e is 17.0 mm
    m, f, mu, a = 0.1, 5.0, 0.5, 0.005
    pts, nrm = [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X]
    r = torque_rule(pts, nrm, [f, f], mu, (0.0, 0.0, -m * GRAVITY), (0, offset_m, 0), a)
    assert r.torque_nm == pytest.approx(m * GRAVITY * offset_m)
    assert r.resist_nm == pytest.approx(2 * (2 / 3) * mu * f * a) and r.torsion_m == pytest.approx(2 / 3 * mu * a)
    assert r.passed is (offset_m < 0.017)
    cfg = GraspConfig(torque=True, torque_pad_radius_m=a)
    e = evaluate(fc(["thumb", "index"], pts, nrm, [f, f]), ObjectProps(m, friction=mu, com=(0, offset_m, 0)), cfg)
    assert e.grasped is (offset_m < 0.017) and e.torque.axis == ("thumb", "index")
    assert e.to_dict()["torque"]["pass"] is e.grasped
    assert any(s.startswith("torque rule") and "thumb-index contact axis" in s for s in e.reasons)
    # the same pinch with the torque rule off (the default) is accepted at any offset
    assert evaluate(fc(["thumb", "index"], pts, nrm, [f, f]), ObjectProps(m, friction=mu, com=(0, 0.05, 0))).grasped


def test_the_torque_rule_counts_a_third_finger_by_its_friction_cone_lever_arm():
    # a middle finger on the index's face, 20 mm beside the axis along y, the centre of mass 30 mm off
    # on the same side: its friction (μ·f along z at 20 mm) resists 0.5·5·0.02 = 50 N·mm about x
    m, f, mu, a = 0.1, 5.0, 0.5, 0.005
    pts = [[-0.02, 0, 0], [0.02, 0, 0], [0.02, 0.02, 0]]
    nrm = [-X, X, X]
    r = torque_rule(pts, nrm, [f, f, f], mu, (0.0, 0.0, -m * GRAVITY), (0, 0.03, 0), a)
    pads = 3 * (2 / 3) * mu * f * a  # the middle finger's normal is along the axis too
    assert r.resist_nm == pytest.approx(pads + mu * f * 0.02)
    assert r.passed and r.torque_nm == pytest.approx(m * GRAVITY * 0.03)
    # a finger pushing along its normal with a lever arm: a finger pressing up from below (inward
    # normal +z) 20 mm beside the axis resists the weight's torque about x by f·20 mm when the centre
    # of mass is on its side, and not at all when it is on the other (μ 0: no friction, no torsion)
    pts3, nrm3 = [[-0.02, 0, 0], [0.02, 0, 0], [0.0, 0.02, -0.01]], [-X, X, -Z]
    push = torque_rule(pts3, nrm3, [f, f, f], 0.0, (0.0, 0.0, -m * GRAVITY), (0, 0.01, 0), a)
    assert push.resist_nm == pytest.approx(f * 0.02) and push.passed
    other = torque_rule(pts3, nrm3, [f, f, f], 0.0, (0.0, 0.0, -m * GRAVITY), (0, -0.01, 0), a)
    assert other.resist_nm == pytest.approx(0.0) and not other.passed
    assert torque_rule([[0, 0, 0]], [X], [f], mu, (0, 0, -1.0), (0, 0.01, 0), a).axis is None


@pytest.mark.parametrize("below_mm", [5.0, 9.0])
def test_the_torque_rule_lets_the_object_swing_within_the_tolerance(below_mm):
    # the pinch of the by-hand case, the centre of mass 22 mm off the axis sideways: at the pose the
    # weight's torque is 0.1·g·22 mm = 21.6 N·mm against 16.67 N·mm. Swung about the axis so that the
    # centre of mass moves 10 mm (a chord: the angle 2·asin(d/2ρ)) the torque is m·g·(horizontal lever):
    # with the centre of mass starting h = `below_mm` under the axis, ρ = √(22² + h²), and the swung
    # torque equals the pads' torsion at h = 6.94 mm (by hand)
    m, f, mu, a = 0.1, 5.0, 0.5, 0.005
    pts, nrm = [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X]
    com = (0.0, 0.022, -below_mm / 1000)
    w = (0.0, 0.0, -m * GRAVITY)
    still = torque_rule(pts, nrm, [f, f], mu, w, com, a)
    assert not still.passed and still.swung_torque_nm is None
    rho = np.hypot(0.022, below_mm / 1000)
    phi = np.arctan2(0.022, below_mm / 1000)  # from straight down
    theta = 2 * np.arcsin(0.01 / (2 * rho))
    expect = m * GRAVITY * rho * np.sin(phi - theta)
    r = torque_rule(pts, nrm, [f, f], mu, w, com, a, swing_m=0.01)
    assert r.swung_torque_nm == pytest.approx(expect, rel=1e-9) and r.torque_nm == pytest.approx(still.torque_nm)
    assert r.passed is bool(expect <= r.resist_nm)
    assert r.passed is (below_mm > 6.94)
    # the swing goes the way the torque drives it: the mirrored centre of mass swings the other way
    mirror = torque_rule(pts, nrm, [f, f], mu, w, (0.0, -0.022, -below_mm / 1000), a, swing_m=0.01)
    assert mirror.swung_torque_nm == pytest.approx(expect, rel=1e-9)
    # through evaluate and the config; the reasons say the swing
    cfg = GraspConfig(torque=True, torque_pad_radius_m=a, torque_swing_m=0.01)
    e = evaluate(fc(["thumb", "index"], pts, nrm, [f, f]), ObjectProps(m, friction=mu, com=com), cfg)
    assert e.grasped is r.passed and e.to_dict()["torque"]["swung_torque_nm"] == pytest.approx(expect)
    assert any("once the object has swung its centre of mass by up to 10 mm" in s for s in e.reasons)
    # a swing across the bottom: a centre of mass 2 mm beside and 20 mm under the axis passes through 0
    assert torque_rule(pts, nrm, [f, f], mu, (0, 0, -10.0), (0.0, 0.002, -0.02), a, swing_m=0.01).swung_torque_nm == 0.0


def test_the_torque_rule_is_not_judged_after_a_failure_and_says_why():
    # the by-hand pinch 18 mm off the axis: too heavy for the cone sum, or held by it and refused by the
    # point-contact LP (no torsion): the torque rule then has passed None and the reasons say which rule failed
    pts, nrm, f = [[-0.02, 0, 0], [0.02, 0, 0]], [-X, X], 5.0
    contacts = fc(["thumb", "index"], pts, nrm, [f, f])
    heavy = evaluate(contacts, ObjectProps(2.0, friction=0.5, com=(0, 0.018, 0)), GraspConfig(torque=True))
    assert not heavy.grasped and not heavy.anti_disturbance.passed and heavy.torque.passed is None
    assert heavy.to_dict()["torque"]["pass"] is None
    assert "not judged: torque rule (anti-disturbance failed)" in heavy.reasons
    lp = evaluate(contacts, ObjectProps(0.1, friction=0.5, com=(0, 0.018, 0)), GraspConfig(torque=True, wrench=True))
    assert lp.anti_disturbance.passed and not lp.wrench.passed and lp.torque.passed is None and not lp.grasped
    assert "not judged: torque rule (the wrench check failed)" in lp.reasons
    assert not any("torque rule" in s for s in evaluate(contacts, ObjectProps(2.0, friction=0.5)).reasons)


def test_the_vectorised_rules_take_the_torque_rule_and_refuse_the_wrench_lp_by_name():
    from vgrasp.rules import SettingsGrid

    g = SettingsGrid.from_configs([GraspConfig(torque=True, torque_pad_radius_m=0.01, torque_swing_m=0.02),
                                   GraspConfig()])
    assert g.setting(0)["torque"] and g.setting(0)["torque_pad_radius_m"] == 0.01
    assert g.setting(0)["torque_swing_m"] == 0.02 and not g.setting(1)["torque"]
    with pytest.raises(ValueError, match="wrench = true"):
        SettingsGrid.from_configs([GraspConfig(wrench=True, torque=True)])
    with pytest.raises(ValueError, match="torque_pad_radius_m"):
        GraspConfig(torque_pad_radius_m=0.0)


def test_object_props_validation():
    with pytest.raises(ValueError, match="-1"):
        ObjectProps(-1.0)
    with pytest.raises(ValueError, match="friction"):
        ObjectProps(1.0, friction=-0.1)
