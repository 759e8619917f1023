"""The tabletop task of seed 000 (issue 6 part 3): determinism, an easy success, a misrecognition, the CLI."""
from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from vgrasp.assess import assess, read_trials_csv
from vgrasp.cli import main
from vgrasp.operators.tabletop_operator import NOISELESS, OperatorNoise
from vgrasp.sim.world import Sim
from vgrasp.tasks.tabletop import (
    DEFAULT_TABLETOP,
    DIRECTIONS,
    KeyPose,
    TabletopConfig,
    TrialSpec,
    run_trial,
    task_script,
    trial_seed,
)

EXACT = replace(DEFAULT_TABLETOP, positioning_sigma_clear_m=0.0, positioning_sigma_occluded_m=0.0)


@pytest.fixture(scope="module")
def msim():
    s = Sim()
    yield s
    s.close()


def test_same_seed_same_trial(msim):
    spec = TrialSpec("teleoperation", 0, trial_seed(7, "teleoperation", 0))
    a, b = run_trial(spec, msim), run_trial(spec, msim)
    assert a.row() == b.row()
    assert a.pairs == b.pairs
    c = run_trial(replace(spec, seed=spec.seed + 1), msim)
    assert c.row() != a.row()  # a different seed is a different trial


@pytest.mark.parametrize("mode", ["demonstration", "semi-teleoperation"])
def test_noiseless_operator_succeeds(msim, mode):
    r = run_trial(TrialSpec(mode, 0, 1, EXACT, NOISELESS), msim)
    assert r.s == 1 and r.cause is None and r.grasped
    assert "grasp-right" in r.actions and r.actions[-1] == "release-right"
    assert abs(r.e) < 1.0  # the shaker barely moves when the jaws close around its centre
    assert r.t > r.robot_s > 0  # operator time + recognition windows + execution


def test_grasp_error_is_the_physical_shift(msim):
    """An operator 10 mm off along the closing axis (world +y for PR) makes the shaker shift ≈ +10 mm."""
    off = np.asarray(DIRECTIONS["forward"]) * 0.010
    script = tuple(KeyPose(k.gesture, tuple(np.asarray(k.tcp) + (off if i < 2 else 0)), k.expect, k.new_place)
                   for i, k in enumerate(task_script(EXACT)))
    r = run_trial(TrialSpec("demonstration", 0, 1, EXACT, NOISELESS, script=script), msim)
    assert 7.0 < r.e < 13.0


def test_wrong_gesture_is_a_misrecognition(msim):
    """The hand opens (PR) right after the grasp: the recogniser issues release-right, which the operator
    did not intend; the shaker is left behind and the cause is 'misrecognition'."""
    cfg = replace(EXACT, max_recoveries=0)
    pre, grasp, tray_rg, release = task_script(cfg)
    script = (pre, grasp, KeyPose("PR", grasp.tcp, None, new_place=False),
              KeyPose("PR", tray_rg.tcp, None), KeyPose("RG", tray_rg.tcp, None, new_place=False), release)
    r = run_trial(TrialSpec("teleoperation", 0, 1, cfg, NOISELESS, script=script), msim)
    assert r.s == 0
    assert r.cause == "misrecognition"
    assert "release-right" in r.undesired
    # with one recovery allowed the operator starts over from where the shaker stands: success, but slower
    ok = run_trial(TrialSpec("teleoperation", 0, 1, replace(cfg, max_recoveries=1), NOISELESS, script=script), msim)
    assert ok.s == 1 and ok.cause is None and "release-right" in ok.undesired
    plain = run_trial(TrialSpec("teleoperation", 0, 1, cfg, NOISELESS), msim)
    assert plain.s == 1 and not plain.undesired
    assert ok.t > plain.t + 5.0


def test_cli_csv_feeds_assess(tmp_path, capsys):
    rc = main(["tabletop", "--mode", "all", "--trials", "2", "--seed", "3", "--json", "--out", str(tmp_path)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["modes"]) == {"demonstration", "teleoperation", "semi-teleoperation"}
    with open(tmp_path / "trials.csv") as fh:
        header = next(csv.reader(fh))
    assert header[:4] == ["mode", "t", "e", "s"]
    trials = read_trials_csv(tmp_path / "trials.csv")
    assert len(trials) == 6
    again = assess(trials)
    assert out["assessment"]["index"] == pytest.approx(dict(zip(again.modes, again.index)), rel=1e-6)
    assert (tmp_path / "index.png").stat().st_size > 0 and (tmp_path / "confusion.png").stat().st_size > 0
    rc = main(["assess", str(tmp_path / "trials.csv"), "--json"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["modes"] == ["demonstration", "teleoperation", "semi-teleoperation"]


def test_bad_input_is_one_line(capsys):
    assert main(["tabletop", "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--trials" in err[0]


def test_config_validation():
    with pytest.raises(ValueError, match="open_rad"):
        TabletopConfig(open_rad=0.9)
    with pytest.raises(ValueError, match="occlusion_finger_p"):
        OperatorNoise(occlusion_finger_p=1.5)
