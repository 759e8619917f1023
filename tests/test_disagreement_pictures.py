"""experiments/disagreement_pictures.py on a real (small) sweep: the pictures of docs/tuning.md's
"Where the default is wrong" come from the candidates the default and physics disagree on, rerun
to the recorded outcome; anything else is a one-line refusal."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "experiments" / "disagreement_pictures.py"
#: the soft pad study's sphere at the materials' μ (its default truth): candidates 0–19 include
#: #2 (accepted, falls), #5 and #19 (refused, held); docs/tuning.md
SWEEP = """name = "disagreement-test"
objects = ["sphere"]
candidates = 20
seed = 0
hand = "right"
physics_friction = ["material"]
[grid]
angle_deg = [80.0]
pairing = ["opposition"]
friction = [0.5]
finger_force = [5.0]
[protocol]
squeeze = "pads"
pad_torsion = "soft"
"""


def _script(*args):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True,
                          timeout=300, env=env, cwd=REPO / "experiments")


@pytest.fixture(scope="module")
def sphere_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("disagree")
    toml = d / "sweep.toml"
    toml.write_text(SWEEP)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    p = subprocess.run([sys.executable, "-m", "vgrasp", "sweep", str(toml), "--out", str(d / "run"), "--workers", "1"],
                       capture_output=True, text=True, timeout=300, env=env, cwd=REPO)
    assert p.returncode == 0, p.stderr
    return toml, d / "run"


@pytest.mark.slow
def test_pictures_of_a_false_positive_and_a_false_negative(sphere_sweep, tmp_path):
    toml, run = sphere_sweep
    out = tmp_path / "pictures.png"
    p = _script(run, "--sweep", toml, "--cases", "sphere#2", "sphere#19", "--out", out)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("sphere#2: rules accept") and "It fails in the" in lines[0]
    assert lines[1].startswith("sphere#19: rules refuse") and "It holds" in lines[1]
    img = cv2.imread(str(out))
    assert img is not None and img.shape == (924, 990, 3)  # two cases of 4.2 in, 9 in wide, at 110 dpi
    for half in (img[:462], img[462:]):  # each case's row shows its hand and object, not a blank
        assert (half < 200).any(axis=2).mean() > 0.05


@pytest.mark.slow
@pytest.mark.parametrize("args, needle", [
    (("--cases", "sphere#0"), "agree on it"),  # accepted and held: no disagreement to show
    (("--cases", "mug#26"), "not among the run's judged candidates"),
    (("--cases", "sphere"), "OBJECT#INDEX"),
])
def test_refusals_are_one_line_exit_2(sphere_sweep, tmp_path, args, needle):
    toml, run = sphere_sweep
    p = _script(run, "--sweep", toml, *args, "--out", tmp_path / "x.png")
    assert p.returncode == 2 and needle in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.slow
def test_a_rerun_under_another_truth_is_refused(sphere_sweep, tmp_path):
    """The point-pad truth gives sphere #19 another outcome than the soft pads the run recorded."""
    toml, run = sphere_sweep
    other = tmp_path / "point.toml"
    other.write_text(SWEEP.replace('pad_torsion = "soft"', 'pad_torsion = "point"'))
    p = _script(run, "--sweep", other, "--cases", "sphere#2", "--out", tmp_path / "x.png")
    assert p.returncode == 2 and "is --sweep the run's config?" in p.stderr, p.stderr
