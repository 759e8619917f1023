"""The Coulomb tests on the project's own hand (`vgrasp friction-check`): two opposed pads at a
commanded force hold a load down to μ = m·g/ΣN_measured and drop it below; a wedge is pushed out
when μ < tan α; the rules' verdicts on both sides; the command's contract and its bad input."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vgrasp.cli import main
from vgrasp.config import GraspConfig
from vgrasp.hand import default_hand
from vgrasp.units import GRAVITY
from vgrasp.validate.friction_check import (BELOW, Case, CheckWorld, check_case, critical_mu, default_cases,
                                            friction_check)

MODEL = default_hand("right")
#: The issue's target on |μ_physical / μ_theory − 1|.
RATIO_DEV = 0.05


@pytest.mark.slow
@pytest.mark.parametrize("obj, mass, squeeze", [("box", 0.05, 5.0), ("cylinder", 0.4, 10.0), ("sphere", 0.2, 1.0)])
def test_two_pads_hold_a_load_down_to_mg_over_measured_normal_force(obj, mass, squeeze):
    case = Case("load", obj, None, mass, squeeze)
    with CheckWorld(MODEL, case) as world:
        mu_phys, hold = critical_mu(world, mass * GRAVITY / (2 * squeeze))
        total = float(sum(hold.pad_forces_n))
        mu_theory = mass * GRAVITY / total
        assert total == pytest.approx(2 * squeeze, rel=0.02)  # the pads press what they are told
        assert mu_phys == pytest.approx(mu_theory, rel=RATIO_DEV)
        assert world.run(1.05 * mu_theory).held
        assert not world.run(0.95 * mu_theory).held


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [10.0, 25.0, 40.0])
def test_a_wedge_is_pushed_out_below_tan_alpha(alpha):
    case = Case("wedge", "prism", alpha, 0.1, 5.0)
    mu_theory = math.tan(math.radians(alpha))
    with CheckWorld(MODEL, case) as world:
        assert world.run(1.05 * mu_theory).held
        assert not world.run(0.95 * mu_theory).held


@pytest.mark.slow
def test_the_rules_reject_below_and_accept_above_the_physical_mu():
    load = check_case(MODEL, Case("load", "cylinder", None, 0.2, 5.0))
    assert load["rules"] == {"below": False, "above": True} and load["rules_right"]
    wedge = check_case(MODEL, Case("wedge", "prism", 25.0, 0.1, 5.0))
    # a fixed 90° Rule 2 accepts a 130° pair whatever μ; θ_crit = 180° − 2·atan μ knows the wedge
    assert wedge["rules_by_angle_mode"]["fixed"] == {"below": True, "above": True}
    assert wedge["rules_by_angle_mode"]["friction"] == {"below": False, "above": True}
    # the default coulomb mode judges the widest pair by θ_crit: right on both sides
    assert wedge["rules_by_angle_mode"]["coulomb"] == {"below": False, "above": True}
    assert wedge["angle_mode"] == "coulomb" and wedge["rules_right"]
    friction = check_case(MODEL, Case("wedge", "prism", 25.0, 0.1, 5.0), GraspConfig(angle_mode="friction"))
    assert friction["rules_right"] and friction["angle_mode"] == "friction"
    for rec in (load, wedge):
        assert abs(rec["ratio"] - 1) <= RATIO_DEV


def test_default_cases():
    cases = default_cases()
    assert [c.test for c in cases].count("load") == 3 and [c.test for c in cases].count("wedge") == 3
    assert {c.squeeze_n for c in cases} == {5.0}
    assert len(default_cases(["box"], None, [0.1, 0.2], [1.0, 2.0])) == 2 * 2 + 3 * 2 * 2
    with pytest.raises(ValueError, match="alpha"):
        Case("wedge", "prism", 75.0, 0.1, 5.0)
    with pytest.raises(ValueError, match="load objects"):
        Case("load", "mug", None, 0.1, 5.0)


@pytest.mark.slow
def test_friction_check_json_contract(capsys):
    assert main(["friction-check", "--json", "--object", "box", "--mass", "0.1", "--alpha", "20"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"cases", "worst_ratio_dev"}
    assert [c["test"] for c in out["cases"]] == ["load", "wedge"]
    for c in out["cases"]:
        assert set(c) >= {"test", "object", "alpha_deg", "mass_kg", "squeeze_n", "measured_normal_n", "mu_theory",
                          "mu_physical", "ratio", "rules"}
        assert set(c["rules"]) == {"below", "above"} and len(c["measured_normal_n"]) == 2
        assert c["ratio"] == pytest.approx(c["mu_physical"] / c["mu_theory"], rel=1e-8)  # 9 figures, at any μ
    assert out["cases"][0]["alpha_deg"] is None and out["cases"][1]["alpha_deg"] == 20.0
    assert out["worst_ratio_dev"] == pytest.approx(max(abs(c["ratio"] - 1) for c in out["cases"]), abs=1e-6)
    assert out["worst_ratio_dev"] <= RATIO_DEV
    assert BELOW == 0.9


@pytest.mark.slow
def test_same_inputs_same_outputs():
    cases = [Case("load", "box", None, 0.1, 5.0)]
    assert friction_check(MODEL, cases) == friction_check(MODEL, cases)


@pytest.mark.slow
@pytest.mark.parametrize("argv, needle", [
    (["--alpha", "70"], "--alpha"), (["--alpha", "nan"], "--alpha"), (["--mass", "0"], "--mass"),
    (["--squeeze", "-1"], "--squeeze"), (["--object", "mug"], "invalid choice"),
    (["--object", "box", "--mass", "5", "--squeeze", "1"], "does not hold below"),
    (["--config", "/nonexistent.toml"], "no such file"), (["--offset", "0"], "--offset"),
    (["--offset", "60"], "--offset"), (["--test", "spin"], "invalid choice"),
    # beyond what the check is measured to hold for: the default rules cannot accept a 50° wedge (its
    # normals 80° apart), and the pads press short of a command above 30 N
    (["--alpha", "50"], "<= 45"), (["--squeeze", "31"], "<= 30"),
    (["--test", "torsion", "--mass", "0.4", "--squeeze", "1", "--offset", "30"], "wrench_torsion_m"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    assert main(["friction-check", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_two_pads_resist_a_torque_about_the_pinch_line_up_to_spinning_friction_times_normal_force():
    # soft-finger contacts: an object whose centre of mass is d off the pinch line holds iff
    # m·g·d ≤ 2·γ·N (γ the pair's spinning friction, here the object's with the pads at 0)
    case = Case("torsion", "sphere", None, 0.1, 5.0, 0.01)
    theory = 0.1 * GRAVITY * 0.01 / (2 * 5.0)
    with CheckWorld(MODEL, case) as world:
        held = world.run(1.05 * theory)
        assert held.held and held.turned_deg < 0.1
        assert sum(held.pad_forces_n) == pytest.approx(10.0, rel=0.02)
        turned = world.run(0.95 * theory)
        assert not turned.held and turned.turned_deg > 1.0
        # the torque alone turns it: at the same γ with the centre of mass on the line it holds
    with CheckWorld(MODEL, Case("load", "sphere", None, 0.1, 5.0)) as world:
        assert world.run(4 * 0.1 * GRAVITY / 10.0).held


@pytest.mark.slow
def test_the_torsion_case_bisects_spinning_friction_and_the_soft_finger_lp_judges_it():
    rec = check_case(MODEL, Case("torsion", "box", None, 0.2, 5.0, 0.02))
    assert rec["mu_theory"] is None and rec["mu_physical"] is None
    assert rec["torsion_theory_m"] == pytest.approx(0.2 * GRAVITY * 0.02 / sum(rec["measured_normal_n"]), rel=1e-5)
    assert rec["ratio"] == pytest.approx(rec["torsion_physical_m"] / rec["torsion_theory_m"], rel=1e-5)
    assert abs(rec["ratio"] - 1) <= RATIO_DEV
    assert rec["rules"] == {"below": False, "above": True} and rec["rules_right"]
    assert rec["lateral_mu"] >= 4 * 0.2 * GRAVITY / 10.0


def test_torsion_cases_only_when_asked():
    assert [c.test for c in default_cases()] == ["load"] * 3 + ["wedge"] * 3
    only = default_cases(offsets=[0.005, 0.02])
    assert {c.test for c in only} == {"torsion"} and len(only) == 3 * 2
    assert {c.offset_m for c in only} == {0.005, 0.02} and {c.mass_kg for c in only} == {0.1}
    both = default_cases(["box"], None, None, None, [0.01], ["load", "torsion"])
    assert [c.test for c in both] == ["load"] * 3 + ["torsion"]
    assert [c.test for c in default_cases(tests=["torsion"])] == ["torsion"] * 3
    with pytest.raises(ValueError, match="offset"):
        Case("torsion", "box", None, 0.1, 5.0)
    with pytest.raises(ValueError, match="only the torsion test"):
        Case("load", "box", None, 0.1, 5.0, 0.01)
    with pytest.raises(ValueError, match="tests must be"):
        default_cases(tests=["spin"])
    # judged at 1.1 × γ ≈ m·g·d / 2N by the wrench LP, whose γ is bounded: refused before any physics
    from vgrasp.config import MAX_WRENCH_TORSION_M
    from vgrasp.validate.friction_check import ABOVE, NoBoundary, TORSION_BOUND_SLACK, torsion_rules

    with pytest.raises(NoBoundary, match="58.9 mm"):
        Case("torsion", "box", None, 0.4, 1.0, 0.03)  # 0.4·g·30 mm / 2 N = 58.9 mm
    d = MAX_WRENCH_TORSION_M / (TORSION_BOUND_SLACK * ABOVE) * 2 * 1.0 / (0.4 * GRAVITY)
    Case("torsion", "box", None, 0.4, 1.0, 0.999 * d)  # just inside: the rules can judge it
    torsion_rules(GraspConfig(), ABOVE * 0.4 * GRAVITY * 0.999 * d / 2.0, 4.0)
    with pytest.raises(NoBoundary):
        Case("torsion", "box", None, 0.4, 1.0, 1.001 * d)


def test_the_cylinder_hull_has_a_facet_centred_under_each_pad():
    # the pads press along x: a facet (two vertex columns at ±x_max) must face each, at the radius
    from vgrasp.validate.friction_check import CYLINDER_FACETS, _cylinder_vertices

    v = np.array(_cylinder_vertices(0.033, 0.12))
    assert len(v) == 2 * CYLINDER_FACETS
    for side in (1, -1):
        x = side * v[:, 0]
        face = v[np.isclose(x, x.max(), atol=1e-12)]
        assert len(face) == 4 and x.max() == pytest.approx(0.033, abs=1e-12)
        assert np.abs(face[:, 1]).max() == pytest.approx(0.033 * math.tan(math.pi / CYLINDER_FACETS))
    # within R·(1/cos(π/N) − 1) of the round side
    assert np.hypot(v[:, 0], v[:, 1]).max() - 0.033 < 5e-5
    with pytest.raises(ValueError, match="even"):
        _cylinder_vertices(0.033, 0.12, 63)


@pytest.mark.slow
def test_a_light_cylinder_under_a_hard_squeeze_holds_down_to_coulomb():
    # the user range's hardest cylinder case (0.49 N weight, 2 × 10 N squeeze): on PyBullet's implicit
    # cylinder the contact normals came out 0.4° and 0.7° off the pinch line, a 0.18 N sideways push,
    # and the critical μ was 1.089 × m·g/ΣN; on the hull they are the pinch line's
    case = Case("load", "cylinder", None, 0.05, 10.0)
    theory = 0.05 * GRAVITY / 20.0
    with CheckWorld(MODEL, case) as world:
        held = world.run(1.03 * theory)
        assert held.held
        assert sum(held.pad_forces_n) == pytest.approx(20.0, rel=0.005)
        normals = np.asarray(held.contacts.normals)
        assert len(normals) == 2
        assert np.degrees(np.arccos(np.abs(normals[:, 0]))).max() < 0.01
        assert not world.run(0.97 * theory).held
        # the implicit cylinder's mass properties: the solid cylinder's inertia
        r, h = 0.033, 0.12
        np.testing.assert_allclose(world.hull_inertia, [0.05 * (3 * r * r + h * h) / 12] * 2 + [0.05 * r * r / 2],
                                   rtol=1e-6)


@pytest.mark.slow
def test_a_steep_wedge_is_pressed_with_the_commanded_force():
    # pinched at the wedge's width, the 40° faces are touched only after each pad retracts 3.2 mm,
    # past its 3 mm travel: the wedge jammed between the pad joints' limits and the pads pressed
    # 21.9 N for 1 N commanded. Held by friction, each face's normal force is F·cos α (the pad's
    # force along the pinch line is N/cos α once friction carries N·tan α along the face)
    alpha = math.radians(40.0)
    case = Case("wedge", "prism", 40.0, 0.4, 1.0)
    with CheckWorld(MODEL, case) as world:
        held = world.run(1.03 * math.tan(alpha))
        assert held.held
        np.testing.assert_allclose(held.pad_forces_n, math.cos(alpha), rtol=0.01)
        assert not world.run(0.97 * math.tan(alpha)).held
