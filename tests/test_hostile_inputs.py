"""Hostile inputs to the grasp tools: each is one stderr line and exit 2, never a traceback, a hang, a
memory error or a silently wrong answer (found by a review that fed every input these commands read;
docs/objects.md, docs/tuning.md). Before the fixes each of these crashed, ran without end, or
answered."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from vgrasp.cli import main

REPO = Path(__file__).resolve().parents[1]
SWEEP = """name = "t"
objects = ["sphere"]
candidates = 2
[grid]
angle_deg = [80.0]
pairing = ["opposition"]
friction = [0.5]
finger_force = [5.0]
"""
CASE = {"object": {"mass": 0.1}, "contacts": [
    {"finger": "thumb", "position": [0, 0, 0], "normal": [1, 0, 0]},
    {"finger": "index", "position": [0.05, 0, 0], "normal": [-1, 0, 0]}]}


def _refused(capsys, argv, needle: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err, err


def _cube(path: Path, size: float) -> Path:
    trimesh.creation.box(extents=(size, size, size)).export(path)
    return path


@pytest.mark.parametrize("toml, needle", [
    (b"\x80\x81\x00", "not UTF-8"),
    (("candidates = " + "9" * 5000 + "\n").encode(), "not a usable sweep TOML"),  # int beyond 4300 digits
    (SWEEP.replace("candidates = 2", "candidates = 1000000000").encode(), "candidates must be an integer in"),
    ((SWEEP + "[protocol]\nhold_s = 1e9\n").encode(), "hold_s must be in"),
    ((SWEEP + "[candidate]\nmax_attempts = 1000000000\n").encode(), "max_attempts must be an integer in"),
    (SWEEP.replace("angle_deg = [80.0]", "angle_deg = [" + ", ".join(str(30 + i / 1000) for i in range(10000))
                   + "]").replace("friction = [0.5]", "friction = [" + ", ".join(str(i / 1000) for i in range(1000))
                                  + "]").encode(), "settings, more than"),
    (SWEEP.replace('name = "t"', 'name = "../../escaped"').encode(), "plain name"),
    (SWEEP.replace("friction = [0.5]", "friction = [1e300]").encode(), "friction"),
    ((SWEEP + 'physics_friction = [1e9]\n').encode(), "physics_friction"),
])
def test_a_hostile_sweep_config_is_refused_before_any_work(tmp_path, capsys, toml, needle):
    p = tmp_path / "s.toml"
    p.write_bytes(toml)
    _refused(capsys, ["sweep", str(p), "--out", str(tmp_path / "out")], needle)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d["object"].update(mass=1e300), "mass must be in"),
    (lambda d: d["object"].update(friction=1e300), "friction must be in"),
    (lambda d: d.update(disturbance=[1e308, 1e308, 1e308]), "disturbance must be at most"),
    (lambda d: d["contacts"][0].update(force=1e300), "force must be at most"),
])
def test_rules_check_refuses_values_that_overflow_its_sums(tmp_path, capsys, mutate, needle):
    doc = json.loads(json.dumps(CASE))
    mutate(doc)
    p = tmp_path / "c.json"
    p.write_text(json.dumps(doc))
    _refused(capsys, ["rules", "check", str(p), "--json", "--wrench"], needle)


def test_rules_check_refuses_an_integer_python_cannot_read(tmp_path, capsys):
    p = tmp_path / "c.json"
    p.write_text(json.dumps(CASE).replace('"mass": 0.1', '"mass": ' + "9" * 5000))
    _refused(capsys, ["rules", "check", str(p)], "not usable JSON")


@pytest.mark.slow
@pytest.mark.parametrize("size, needle", [(1e-7, "m across"), (100.0, "scale = 0.001")])
def test_a_mesh_no_hand_can_grasp_is_refused(tmp_path, capsys, size, needle):
    """A 0.1 µm cube crashed the contacts (zero face normals); a 100 m one — a 100 mm part exported in
    millimetres — ran, with no candidate."""
    _refused(capsys, ["grasps", str(_cube(tmp_path / "c.obj", size)), "--n", "2", "--no-physics"], needle)


@pytest.mark.slow
def test_a_urdf_origin_of_nan_is_refused(tmp_path, capsys):
    _cube(tmp_path / "box.stl", 0.05)
    u = tmp_path / "o.urdf"
    u.write_text('<?xml version="1.0"?><robot name="r"><link name="a"><collision><origin xyz="nan 0 0"/>'
                 '<geometry><mesh filename="box.stl"/></geometry></collision></link></robot>')
    _refused(capsys, ["grasps", str(u), "--n", "2", "--no-physics"], "finite numbers")


@pytest.mark.slow
def test_saved_poses_the_hand_cannot_take_or_nested_without_end_are_refused(tmp_path, capsys):
    assert main(["grasps", "box", "--n", "2", "--no-physics", "--out", str(tmp_path / "r"), "--json"]) == 0
    capsys.readouterr()
    head, *rows = (tmp_path / "r" / "poses.jsonl").read_text().splitlines()
    row = json.loads(rows[0])
    row["angles"][1][1] = 1e6
    bad = tmp_path / "angle.jsonl"
    bad.write_text(head + "\n" + json.dumps(row) + "\n")
    _refused(capsys, ["grasps", "box", "--poses", str(bad), "--no-physics"], "outside the hand's limits")
    deep = tmp_path / "deep.jsonl"
    deep.write_text(head + "\n" + "[" * 100_000 + "]" * 100_000 + "\n")
    _refused(capsys, ["grasps", "box", "--poses", str(deep), "--no-physics"], "nested too deeply")


@pytest.mark.slow
@pytest.mark.parametrize("flag", ["--physics-friction", "--friction"])
def test_grasps_refuses_a_friction_no_material_has(capsys, flag):
    _refused(capsys, ["grasps", "box", "--n", "2", flag, "1e9"], flag)


@pytest.mark.slow
def test_a_visual_file_pybullet_cannot_read_keeps_stdout_one_json_object(tmp_path):
    """PyBullet's importer prints its warnings on the C stdout; `--json` must still be one object."""
    _cube(tmp_path / "box.stl", 0.05)
    (tmp_path / "text.obj").write_text("this is not a mesh\n")
    spec = tmp_path / "t.toml"
    spec.write_text('name = "t"\nmesh = "box.stl"\nvisual = "text.obj"\n[material]\npreset = "wood"\n')
    env = dict(os.environ, PYTHONPATH=str(REPO), VGRASP_CACHE=str(tmp_path / "cache"))
    p = subprocess.run([sys.executable, "-m", "vgrasp", "grasps", str(spec), "--n", "2", "--json"],
                       capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["candidates"] == 2 and np.isfinite(doc["agreement"])
