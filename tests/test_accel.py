"""The compiled fast path (vgrasp._accel) against the pure-Python reference it replaces per frame.

The fast path may only *accept* frames, never reject them: whatever it is unsure of goes to the
Python parser. So for any input, clean or broken, ``parse_v6_frame`` (fast path first) and
``_parse_v6_frame`` (the reference alone) must give the same outcome bit for bit.
"""
from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import RECORDINGS, recording
from vgrasp import accel
from vgrasp.hand import default_hand
from vgrasp.leap import protocol
from vgrasp.leap.frame import FAST_LAYOUT, FrameError
from vgrasp.leap.playback import open_source, v6_frames

pytestmark = pytest.mark.skipif(os.environ.get(accel.PURE_ENV), reason="VGRASP_PURE is set: reference only")

FIELDS = ("side", "hand_id", "palm_position", "palm_normal", "palm_direction", "palm_velocity", "joints", "carp",
          "bases", "grab_strength", "pinch_strength", "extended", "confidence", "palm2world", "palm_quat")


def outcome(parse, obj):
    """Everything a parser's result says, in comparable form (arrays as exact bytes)."""
    try:
        frame, errors = parse(obj)
    except FrameError as exc:
        return ("raised", exc.reason, str(exc))
    hands = []
    for h in frame.hands:
        row = []
        for k in FIELDS:
            v = getattr(h, k)
            if isinstance(v, np.ndarray):
                assert not v.flags.writeable, k
                row.append((k, v.shape, v.dtype.str, v.tobytes()))
            else:
                row.append((k, type(v).__name__, v))
        hands.append(tuple(row))
    return ("ok", type(frame.timestamp).__name__, frame.timestamp, frame.frame_id, tuple(hands),
            tuple((e.reason, str(e)) for e in errors))


@pytest.fixture(scope="module")
def v6_by_file():
    if not RECORDINGS:
        pytest.skip("no shared recordings")
    return {p.name: v6_frames(open_source(p)) for p in RECORDINGS}


def test_extension_is_built():
    """pip install builds it (setup.py); without it the per-frame targets of vgrasp bench are out of reach."""
    assert accel.enabled(), accel.reason


def test_a_stale_build_is_refused(tmp_path, monkeypatch):
    """An extension built from another version of _accel.c is not used (editable installs)."""
    import vgrasp.accel as mod

    fake = tmp_path / "accel.py"
    (tmp_path / "_accel.c").write_text("/* another version */\n")
    monkeypatch.setattr(mod, "__file__", str(fake))
    monkeypatch.setattr(mod, "_loaded", False)
    monkeypatch.setattr(mod, "_module", None)
    try:
        assert mod.module() is None and "older than" in mod.reason
    finally:
        monkeypatch.undo()
        mod._loaded = False
        mod.reason = ""
    assert mod.enabled()


def test_layout_matches_the_python_side():
    lay = accel.module().LAYOUT
    assert {k: v[0] for k, v in FAST_LAYOUT.items()} == {k: v for k, v in lay.items() if k != "size"}
    end = max(i + math.prod(sh) for i, sh in FAST_LAYOUT.values())
    assert lay["size"] == end


def test_every_recorded_frame_takes_the_fast_path_with_identical_results(v6_by_file):
    fast = accel.module()
    for name, objs in v6_by_file.items():
        taken = 0
        for obj in objs:
            if fast.frame_v6(obj) is not None:
                taken += 1
            assert outcome(protocol.parse_v6_frame, obj) == outcome(protocol._parse_v6_frame, obj), name
        assert taken == len(objs), f"{name}: {len(objs) - taken} clean frames missed the fast path"


def test_retarget_matches_the_reference_on_every_recorded_hand(v6_by_file):
    """Same angles to rounding (the reference's 3x3 products go through numpy's matmul)."""
    worst = 0.0
    with_bases = 0
    for objs in v6_by_file.values():
        for obj in objs:
            frame, _ = protocol.parse_v6_frame(obj)
            for h in frame.hands:
                model = default_hand(h.side)
                bp = None if h.bases is None else h.bases @ h.palm2world
                with_bases += bp is not None
                got = model.retarget(h)
                ref = model._retarget_py(h.joints, h.palm2world, bp)
                assert got.shape == (5, 4) and got.flags.writeable
                worst = max(worst, float(np.max(np.abs(got - ref))))
    assert worst < 1e-12
    assert with_bases > 100  # layout-2 frames carry bone bases: that branch is compared too


def test_retarget_refers_odd_arrays_to_the_reference():
    model = default_hand("right")
    q = np.random.default_rng(3).uniform(model.limits[..., 0], model.limits[..., 1])
    joints = model.fk(q)
    strided = np.asfortranarray(joints)  # not C-contiguous: the compiled path refuses, the reference copes
    assert np.allclose(model.retarget_palm(strided), model._retarget_py(joints, np.eye(3), None), atol=1e-12)


# -- broken input: both paths must agree on every outcome ------------------------------------------
ODD_VALUES = [None, True, False, "x", "", 0, 1, -1, 7, 0.0, -0.0, 1e-320, 1e301, -1e308, 10 ** 400, float("nan"),
              float("inf"), -float("inf"), [], {}, [1.0], [1.0, 2.0], [1.0, 2.0, 3.0], [1, 2, 3], [0.0, 0.0, 0.0],
              [0.0, 1.0, 0.0], [0.6, 0.0, 0.0], [1.04, 0.0, 0.0], (1.0, 2.0, 3.0), [[1.0, 2.0, 3.0]], "right", "left"]


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _mutate(obj, data):
    paths = [p for p in _paths(obj) if p]
    path = data.draw(st.sampled_from(paths))
    parent = obj
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    action = data.draw(st.sampled_from(["replace", "replace", "replace", "delete", "duplicate", "scale"]))
    if action == "delete":
        del parent[key]
    elif action == "duplicate":
        if isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
        else:
            parent[key] = copy.deepcopy(parent[key])
    elif action == "scale" and isinstance(parent[key], float):
        parent[key] = parent[key] * data.draw(st.sampled_from([0.0, -1.0, 1.06, 0.94, 0.5, 1e300, 2.0]))
    else:
        parent[key] = copy.deepcopy(data.draw(st.sampled_from(ODD_VALUES)))


@pytest.fixture(scope="module")
def base_frames(v6_by_file):
    picks = []
    for name, objs in sorted(v6_by_file.items()):
        picks += [objs[0], objs[len(objs) // 2]]
        two = [o for o in objs if isinstance(o, dict) and len(o.get("hands") or ()) == 2]
        picks += two[:2]
    return picks


@settings(max_examples=400, deadline=None)
@given(data=st.data())
def test_fast_path_agrees_with_the_reference_on_broken_frames(base_frames, data):
    obj = copy.deepcopy(data.draw(st.sampled_from(base_frames)))
    for _ in range(data.draw(st.integers(1, 3))):
        if not isinstance(obj, (dict, list)) or not list(_paths(obj))[1:]:
            break
        _mutate(obj, data)
    assert outcome(protocol.parse_v6_frame, obj) == outcome(protocol._parse_v6_frame, obj)


@pytest.mark.parametrize("key", ["palmPosition", "palmVelocity", "mcpPosition"])
def test_signed_zeros_convert_alike(base_frames, key):
    """Leap → world is a signed permutation applied exactly on both paths, so -0.0 stays -0.0
    (a matrix product's ±0.0 terms would decide the sign by summation order)."""
    import itertools

    for vec in itertools.product([-0.0, 0.0, -1.5, 2.5], repeat=3):
        obj = copy.deepcopy(base_frames[0])
        target = obj["hands"][0] if key.startswith("palm") else obj["pointables"][1]
        target[key] = list(vec)
        assert outcome(protocol.parse_v6_frame, obj) == outcome(protocol._parse_v6_frame, obj), vec


@settings(max_examples=100, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=3),
                    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(
                        st.sampled_from(["id", "timestamp", "hands", "pointables", "type", "handId"]), kids, max_size=4),
                    max_leaves=20))
def test_fast_path_agrees_on_arbitrary_json(obj):
    assert outcome(protocol.parse_v6_frame, obj) == outcome(protocol._parse_v6_frame, obj)


def test_pure_switch_runs_the_reference_and_replays_alike():
    """VGRASP_PURE=1: the extension is not used, and a replay reports the same figures."""
    path = str(recording("pinch-57fps.json.lz"))
    env_pure = {**os.environ, accel.PURE_ENV: "1"}
    code = "import vgrasp.accel as a; print(a.enabled())"
    assert subprocess.run([sys.executable, "-c", code], env=env_pure, capture_output=True, text=True,
                          check=True).stdout.strip() == "False"
    outs = []
    for env in (env_pure, dict(os.environ)):
        r = subprocess.run([sys.executable, "-m", "vgrasp", "replay", path, "--json"], env=env,
                           capture_output=True, text=True, check=True)
        d = json.loads(r.stdout)
        d.pop("realtime_factor")
        outs.append(d)
    pure, fast = outs
    assert pure["frames"] == fast["frames"] and pure["calibration"] == fast["calibration"]
    for key in ("kinematic_error_mm", "tracking_error_mm"):
        for stat in ("median", "p95", "max"):
            assert fast[key][stat] == pytest.approx(pure[key][stat], abs=1e-3), (key, stat)
