"""Contacts at the boundary: validation, per-finger aggregation (docs/rules.md), the PyBullet read-out."""
import math

import numpy as np
import pytest

from hypothesis import given, settings, strategies as st

from vgrasp.contacts import (
    ELEMENTS,
    PALM_INDEX,
    Contact,
    ContactSet,
    FingerContacts,
    aggregate_by_finger,
    contacts_from_pybullet,
    pooled_from_pybullet,
)
from vgrasp.units import FINGERS


def C(finger, p, n, f=None, bone=None):
    return Contact(point=p, normal=n, force=f, finger=finger, bone=bone)


def test_contact_validates_and_quotes_the_value():
    with pytest.raises(ValueError, match=r"unit 3-vector, got \[0.0, 0.0, 0.0\]"):
        C("thumb", [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match=r"unit 3-vector, got \[0.0, 0.0, 2.0\]"):
        C("thumb", [0, 0, 0], [0, 0, 2])
    with pytest.raises(ValueError, match="'toe'"):
        C("toe", [0, 0, 0], [0, 0, 1])
    with pytest.raises(ValueError, match="finite"):
        C("index", [0, math.nan, 0], [0, 0, 1])
    with pytest.raises(ValueError, match="-1.0"):
        C("index", [0, 0, 0], [0, 0, 1], -1.0)
    with pytest.raises(ValueError, match="3 numbers"):
        C("index", [0, 0], [0, 0, 1])


def test_contact_renormalises_a_rounded_normal():
    c = C("palm", [0, 0, 0], [0.7071, 0.7071, 0.0], 1.0)
    assert np.linalg.norm(c.normal) == pytest.approx(1.0, abs=1e-15)
    assert c.element == PALM_INDEX


def test_aggregate_weighted_means_by_hand():
    cs = [
        C("index", [0.0, 0, 0], [1, 0, 0], 1.0),
        C("index", [0.03, 0, 0], [0, 1, 0], 3.0),
        C("thumb", [0, 0.01, 0], [0, 0, -1], 2.0),
        C("palm", [0, 0, 0.05], [0, 0, 1], 4.0),
    ]
    fc = aggregate_by_finger(cs)
    assert fc.names == ("thumb", "index")  # ascending codes; palm apart
    # index: weights 1/4, 3/4 -> position x = 0.0225, normal ∝ (0.25, 0.75, 0) re-normalised
    np.testing.assert_allclose(fc.points[1], [0.0225, 0, 0], atol=1e-15)
    np.testing.assert_allclose(fc.normals[1], np.array([1, 3, 0]) / math.sqrt(10), atol=1e-15)
    assert fc.forces.tolist() == [2.0, 4.0]
    p, n, f = fc.palm
    np.testing.assert_allclose(p, [0, 0, 0.05])
    assert f == 4.0 and fc.n_points == 4


def test_zero_total_force_uses_plain_means_and_unknown_forces_too():
    for f in (0.0, None):
        fc = aggregate_by_finger([C("ring", [0, 0, 0], [1, 0, 0], f), C("ring", [0.02, 0, 0], [0, 1, 0], f)])
        np.testing.assert_allclose(fc.points[0], [0.01, 0, 0], atol=1e-15)
        np.testing.assert_allclose(fc.normals[0], [math.sqrt(0.5), math.sqrt(0.5), 0], atol=1e-15)
    assert math.isnan(fc.forces[0])


def test_mixed_known_and_unknown_forces_on_one_finger_is_refused():
    with pytest.raises(ValueError, match="mixes"):
        aggregate_by_finger([C("ring", [0, 0, 0], [1, 0, 0], 1.0), C("ring", [0, 0, 0], [1, 0, 0], None)])


def test_cancelling_normals_take_the_strongest_point():
    fc = aggregate_by_finger([C("pinky", [0, 0, 0], [1, 0, 0], 1.0), C("pinky", [0, 0, 0], [-1, 0, 0], 1.0 + 0.0)])
    assert np.linalg.norm(fc.normals[0]) == pytest.approx(1.0)


def test_contact_set_round_trip_and_validation():
    cs = ContactSet.from_contacts([C("thumb", [0, 0, 0], [0, 0, 1], 1.0, "distal"), C("palm", [1, 0, 0], [1, 0, 0])])
    assert len(cs) == 2 and cs.bones == ("distal", None)
    back = cs.to_contacts()
    assert back[1].force is None and back[0].bone == "distal"
    with pytest.raises(ValueError, match="codes 0..5"):
        ContactSet(np.zeros((1, 3)), [[0, 0, 1]], [1.0], [7])
    with pytest.raises(ValueError, match="unit"):
        ContactSet(np.zeros((1, 3)), [[0, 0, 3]], [1.0], [0])
    assert len(aggregate_by_finger(ContactSet.empty())) == 0


def test_finger_contacts_refuses_duplicates():
    with pytest.raises(ValueError, match="once"):
        FingerContacts.from_fingers(["thumb", "thumb"], np.zeros((2, 3)), [[0, 0, 1], [0, 0, 1]])


def _pb_point(a, b, link_a, link_b, pos_a, pos_b, normal_on_b, force):
    return (0, a, b, link_a, link_b, pos_a, pos_b, normal_on_b, -0.001, force, 0.0, (1, 0, 0), 0.0, (0, 1, 0))


def test_contacts_from_pybullet_sign_and_position():
    hand, obj = 1, 7
    links = {3: ("index", "distal"), -1: ("palm", None)}
    pts = [
        # object is B: contactNormalOnB points from B (object) toward A (hand) = outward already
        _pb_point(hand, obj, 3, -1, (0.1, 0, 0), (0.099, 0, 0), (1, 0, 0), 2.5),
        # object is A: outward normal of A is minus contactNormalOnB
        _pb_point(obj, hand, -1, -1, (0, 0, 0.05), (0, 0, 0.051), (0, 0, -1), 1.0),
        # a link not in the map (e.g. the wrist) and a pair without the object are skipped
        _pb_point(hand, obj, 9, -1, (0, 0, 0), (0, 0, 0), (1, 0, 0), 1.0),
        _pb_point(hand, 3, 3, -1, (0, 0, 0), (0, 0, 0), (1, 0, 0), 1.0),
    ]
    fc = contacts_from_pybullet(pts, obj, links)
    assert fc.names == ("index",) and fc.n_points == 2
    np.testing.assert_allclose(fc.normals[0], [1, 0, 0])
    np.testing.assert_allclose(fc.points[0], [0.099, 0, 0])  # the point on the object
    assert fc.forces.tolist() == [2.5]
    p, n, f = fc.palm
    np.testing.assert_allclose(n, [0, 0, 1])
    np.testing.assert_allclose(p, [0, 0, 0.05])
    assert f == 1.0
    assert fc.as_lists == (fc.fingers.tolist(), fc.points.tolist(), fc.normals.tolist(), fc.forces.tolist())
    assert len(contacts_from_pybullet(pts, obj, links, hand_id=99)) == 0
    assert contacts_from_pybullet(pts, obj, links, hand_id=99).n_points == 0


_LINKS = {-1: ("palm", None), **{i: (name, "distal") for i, name in enumerate(FINGERS)}}
_coord = st.floats(-0.5, 0.5, allow_nan=False)
_unit = st.tuples(_coord, _coord, _coord).filter(lambda v: 0.1 < math.sqrt(sum(x * x for x in v))).map(
    lambda v: tuple(x / math.sqrt(sum(y * y for y in v)) for x in v))
_point = st.tuples(st.booleans(), st.sampled_from(sorted(_LINKS)), st.tuples(_coord, _coord, _coord), _unit,
                   st.floats(-1.0, 20.0, allow_nan=False) | st.just(math.nan))


def _as_contact_set(pts, obj):
    """The points as a ContactSet the way the module doc describes the read-out (object's side, outward normal)."""
    rows = []
    for cp in pts:
        on_b = cp[2] == obj
        link = cp[3] if on_b else cp[4]
        n = np.array(cp[7]) * (1.0 if on_b else -1.0)
        f = cp[9] if cp[9] > 0.0 else 0.0
        rows.append((cp[6] if on_b else cp[5], n, f, ELEMENTS.index(_LINKS[link][0])))
    if not rows:
        return ContactSet.empty()
    return ContactSet(np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), np.array([r[2] for r in rows]),
                      np.array([r[3] for r in rows]))


@given(st.lists(_point, max_size=12))
@settings(max_examples=200, deadline=None)
def test_read_out_is_the_aggregate_of_the_checked_points(points):
    """contacts_from_pybullet gives, bit for bit, aggregate_by_finger of the same points as a ContactSet."""
    hand, obj = 1, 7
    pts = [_pb_point(obj, hand, -1, link, p, p, n, f) if a else _pb_point(hand, obj, link, -1, p, p, n, f)
           for a, link, p, n, f in points]
    got = contacts_from_pybullet(pts, obj, _LINKS, hand)
    want = aggregate_by_finger(_as_contact_set(pts, obj))
    assert got.as_lists == want.as_lists and got.n_points == want.n_points == len(pts)
    assert got.points.tolist() == want.points.tolist() and got.normals.tolist() == want.normals.tolist()
    assert (got.palm is None) == (want.palm is None)
    if got.palm is not None:
        assert [got.palm[0].tolist(), got.palm[1].tolist(), got.palm[2]] == \
            [want.palm[0].tolist(), want.palm[1].tolist(), want.palm[2]]


def test_pooled_read_out_makes_one_virtual_finger_per_hand():
    obj, right, left = 7, 1, 2
    links = {-1: ("palm", None), 3: ("thumb", "distal"), 4: ("index", "distal")}
    r = [_pb_point(right, obj, -1, -1, (0.1, 0, 0), (0.1, 0, 0), (1, 0, 0), 2.0),
         _pb_point(right, obj, 3, -1, (0.1, 0.02, 0), (0.1, 0.02, 0), (1, 0, 0), 2.0)]
    lf = [_pb_point(obj, left, -1, 4, (-0.1, 0, 0), (-0.1, 0, 0), (1, 0, 0), 3.0)]
    fc = pooled_from_pybullet([(r, links, right), (lf, links, left)], obj)
    assert fc.names == ("thumb", "index") and fc.palm is None and fc.n_points == 3
    np.testing.assert_allclose(fc.points, [[0.1, 0.01, 0], [-0.1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(fc.normals, [[1, 0, 0], [-1, 0, 0]])
    assert fc.forces.tolist() == [4.0, 3.0]
    one = pooled_from_pybullet([((), {}, None), (lf, links, left)], obj)
    assert one.names == ("index",)
    assert len(pooled_from_pybullet([((), {}, None), ((), {}, None)], obj)) == 0


@pytest.mark.parametrize("pos, normal, force, match", [
    ((0, math.nan, 0), (1, 0, 0), 1.0, r"contact point must be finite, got \[0.0, nan, 0.0\]"),
    ((0, 0, 0), (0, 0, 2), 1.0, r"unit 3-vector, got \[0.0, 0.0, 2.0\] \(length 2\)"),
    ((0, 0, 0), (0, 0, 0), 1.0, r"unit 3-vector, got \[0.0, 0.0, 0.0\]"),
    ((0, 0, 0), (math.nan, 0, 0), 1.0, "unit 3-vector, got \\[nan"),
    ((0, 0, 0), (1, 0, 0), math.inf, "contact force must be finite and >= 0 N, got inf"),
])
def test_read_out_refuses_a_bad_point_quoting_it(pos, normal, force, match):
    pts = [_pb_point(1, 7, 3, -1, pos, pos, normal, force)]
    with pytest.raises(ValueError, match=match):
        contacts_from_pybullet(pts, 7, {3: ("index", None)})


def test_read_out_takes_a_nan_or_negative_force_as_zero_and_finite_sums_that_overflow():
    pts = [_pb_point(1, 7, 3, -1, (0, 0, 0), (0, 0, 0), (1, 0, 0), math.nan),
           _pb_point(1, 7, 4, -1, (0, 0, 0), (0, 0, 0), (1, 0, 0), -1e-6),
           _pb_point(1, 7, 5, -1, (1e308, 1e308, 0), (1e308, 1e308, 0), (1, 0, 0), 1.0)]
    fc = contacts_from_pybullet(pts, 7, {3: ("index", None), 4: ("ring", None), 5: ("pinky", None)})
    assert fc.forces.tolist() == [0.0, 0.0, 1.0]
