"""Scenes: every shipped scene loads, stands still in physics, and bad scene files are one line + exit 2."""
from __future__ import annotations

import numpy as np
import pybullet
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import RECORDINGS, recording
from vgrasp.cli import main
from vgrasp.leap.playback import read_recording
from vgrasp.objects.scenes import SCENES_DIR, _quat_from_rpy_deg, load_scene, shipped_scenes
from vgrasp.sim.scene import load_scene_into

SCENES = shipped_scenes()
#: A scene object on its support may move this much (m) in a second with no hand. The ~1 mm an object rises
#: onto PyBullet's contact margin is settled before the records are taken; measured: every shipped object then
#: moves < 0.1 mm (the pepper shaker lying in pinch_demo 0.05 mm, since it rests on a face of its 24-sided
#: mesh; on an edge, as first shipped, it rolled 3.9 mm: docs/sessions.md).
STILL_M = 0.001
#: "Within reach" of the recorded right hands: an object's nearest point at most this far (m) from the median
#: right palm of the shared recordings (a forearm's short reach; the palm moves 5-10 cm in the recordings).
REACH_M = 0.15


def test_the_shipped_scenes():
    assert {"tabletop", "gun", "grab_demo"} <= set(SCENES)
    names = {o.spec.name for o in load_scene("tabletop").objects}
    assert {"sphere", "box", "cylinder", "mug", "pepper_shaker"} <= names
    assert "gun" in {o.spec.name for o in load_scene("gun").objects}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENES)
def test_every_shipped_scene_loads_and_stands_still(name, sim):
    scene = load_scene(name)
    assert load_scene(SCENES_DIR / f"{name}.toml") == scene  # a name or its file: the same record
    loaded = load_scene_into(sim, scene)
    assert [o.name for o in loaded.objects] == [o.name for o in scene.objects]
    assert loaded.movable(), "a scene without a graspable object"
    sim.step(240)
    for o in loaded.objects:
        pos, _ = o.body.pose()
        assert np.linalg.norm(pos - o.position0) < STILL_M, (o.name, pos, o.position0)
        if o.entry.stands:  # stood on its support: resting on it, not inside it
            assert o.body.lowest_z() == pytest.approx(scene.support_z(*o.entry.position), abs=0.002)


def _right_hands():
    if not RECORDINGS:
        pytest.skip("no shared recordings")
    joints, palms = [], []
    for path in RECORDINGS:
        for fr in read_recording(path).frames:
            h = fr.hand("right")
            if h is not None:
                joints.append(np.vstack([h.joints.reshape(-1, 3), h.palm_position]))
                palms.append(h.palm_position)
    return np.concatenate(joints), np.median(np.array(palms), axis=0)


def _box_distance(points, lo, hi):
    return np.linalg.norm(np.maximum(np.maximum(lo - points, 0.0), points - hi), axis=-1)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tabletop", "gun"])
def test_objects_are_within_reach_of_the_recorded_right_hands_and_clear_of_them(name, sim):
    joints, palm = _right_hands()
    loaded = load_scene_into(sim, name)
    for o in loaded.movable():
        v = o.body.world_vertices()
        lo, hi = v.min(axis=0), v.max(axis=0)
        assert _box_distance(palm[None], lo, hi)[0] <= REACH_M, o.name
        assert _box_distance(joints, lo, hi).min() > 0.005, f"{o.name} overlaps a recorded right hand"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-180, 180, allow_nan=False), min_size=3, max_size=3))
def test_rpy_is_pybullets_euler_convention(rpy):
    q = np.array(_quat_from_rpy_deg(rpy))
    ref = np.array(pybullet.getQuaternionFromEuler(np.radians(rpy)))
    assert min(np.abs(q - ref).max(), np.abs(q + ref).max()) < 1e-9


BAD = [
    ("position = [0.1]", "object[0].position"),
    ('object = "no_such_thing"', "object[0].object"),
    ("fixed = 1", "object[0].fixed"),
    ("orientation = [0, 0, 0, 2]", "object[0].orientation"),
    ("rpy_deg = [0, 0]", "object[0].rpy_deg"),
    ("colour = 3", "object[0]: unknown keys ['colour']"),
    ("position = [100.0, 20.0]", "object[0].position"),
]


def _scene_text(object_line: str) -> str:
    obj = {"object": 'object = "box"', "position": "position = [0.0, 0.1]"}
    key = object_line.split("=")[0].strip()
    if key in obj:
        obj[key] = object_line
    else:
        obj["extra"] = object_line
    return "name = \"bad\"\n[[object]]\n" + "\n".join(obj.values()) + "\n"


@pytest.mark.parametrize("line,key", BAD)
def test_a_bad_object_entry_is_one_line_naming_the_file_and_the_key(tmp_path, capsys, line, key):
    path = tmp_path / "bad.toml"
    path.write_text(_scene_text(line))
    assert main(["replay", str(recording("grab.json.lz")), "--scene", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(path) in err and key in err, err


@pytest.mark.parametrize("text,key", [
    ("[table]\ntop_z = 0.1\ncenter = [0, 0]\n", "table.size"),
    ("[table]\ntop_z = 0.1\ncenter = [0, 0]\nsize = [0.3, -1]\n", "table.size"),
    ("ground = \"yes\"\n", "ground"),
    ("[engine]\npairing = \"sometimes\"\n", "engine"),
    ("[[object]]\nobject = \"box\"\nposition = [0, 0]\n[[object]]\nobject = \"box\"\nposition = [0.1, 0]\n",
     "unique"),
    ("wobble = 1\n", "unknown keys ['wobble']"),
    ("name = \"x\"\n[[object\n", "not valid TOML"),
])
def test_bad_scene_tables_are_one_line(tmp_path, capsys, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["replay", str(recording("grab.json.lz")), "--scene", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(path) in err and key in err, err


def test_unknown_scene_names_the_shipped_ones(capsys):
    assert main(["replay", str(recording("grab.json.lz")), "--scene", "kitchen"]) == 2
    err = capsys.readouterr().err
    assert "kitchen" in err and "tabletop" in err
