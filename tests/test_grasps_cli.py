"""``vgrasp grasps``: JSON contract, candidate details in the output folder, pictures, bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

CONTRACT = {"object", "candidates", "accepted", "stable", "agreement", "precision", "recall", "f1", "force_closure",
            "force_closure_stable"}


def _run(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "vgrasp", "grasps", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasps")
    r = _run("sphere", "--n", "8", "--seed", "1", "--json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), out


@pytest.mark.slow
def test_json_contract_and_consistency(sphere_run):
    obj, out = sphere_run
    assert CONTRACT <= set(obj)
    assert obj["object"] == "sphere"
    assert obj["surface"] == "mesh"  # one body: the mesh as read (docs/objects.md, hull sets)
    recs = [json.loads(line) for line in (out / "candidates.jsonl").read_text().splitlines()]
    assert len(recs) == obj["candidates"] > 0
    assert obj["accepted"] == sum(r["accepted"] for r in recs)
    assert obj["stable"] == sum(r["stable"] for r in recs)
    assert obj["agreement"] == pytest.approx(sum(r["accepted"] == r["stable"] for r in recs) / len(recs))
    tp = sum(r["accepted"] and r["stable"] for r in recs)
    assert obj["precision"] == pytest.approx(tp / obj["accepted"] if obj["accepted"] else 0.0)
    assert obj["force_closure"] == sum(r["force_closure"]["closure"] for r in recs)
    assert obj["force_closure_stable"] == sum(r["force_closure"]["closure"] and r["stable"] for r in recs)
    assert 0 <= obj["force_closure_stable"] <= min(obj["force_closure"], obj["stable"])
    for r in recs:
        assert r["rules"]["grasped"] == r["accepted"]
        assert r["rules"]["reasons"]
        assert r["truth"]["material"]["friction"] == pytest.approx(0.9)  # rubber
    pics = obj["pictures"]
    assert pics and all((out / p).is_file() for p in pics)
    assert (out / "summary.json").is_file() and (out / "poses.jsonl").is_file()


@pytest.mark.slow
def test_saved_poses_are_evaluated_again_identically(sphere_run, tmp_path):
    obj, out = sphere_run
    r = _run("sphere", "--poses", str(out / "poses.jsonl"), "--json")
    assert r.returncode == 0, r.stderr
    again = json.loads(r.stdout)
    for k in CONTRACT:
        assert again[k] == obj[k], k


@pytest.mark.slow
def test_rules_only_and_flags(tmp_path):
    r = _run("box", "--n", "3", "--no-physics", "--angle", "100", "--pairing", "opposition", "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["stable"] is None and obj["f1"] is None
    assert obj["rules"]["angle_deg"] == 100.0 and obj["rules"]["pairing"] == "opposition"


@pytest.mark.slow
@pytest.mark.parametrize("args, needle", [(("no_such_object",), "no_such_object"), (("box", "--n", "0"), "--n"),
                                          (("box", "--squeeze", "0"), "--squeeze"),
                                          (("box", "--squeeze", "31"), "<= 30"),
                                          (("box", "--finger-force", "40"), "give --squeeze N")])
def test_bad_input_is_one_line_exit_2(args, needle):
    r = _run(*args)
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert r.returncode == 2 and len(lines) == 1 and needle in lines[0] and r.stdout == ""


@pytest.mark.slow
@pytest.mark.parametrize("flags, rules_n, pads_n", [(("--finger-force", "2.5"), 2.5, 2.5),
                                                    (("--squeeze", "8"), 5.0, 8.0)])
def test_the_truth_presses_the_rules_finger_force_unless_told(tmp_path, flags, rules_n, pads_n):
    """The physics squeeze defaults to the rules' finger force (one premise for both); --squeeze sets it
    apart. The pads measure it back; the records keep their keys."""
    from vgrasp.validate.physics_truth import PAD_FORCE_TOLERANCE

    r = _run("sphere", "--n", "3", "--seed", "1", "--json", "--out", str(tmp_path / "o"), *flags)
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["rules"]["finger_force"] == rules_n and obj["squeeze_n"] == pads_n
    recs = [json.loads(line) for line in (tmp_path / "o" / "candidates.jsonl").read_text().splitlines()]
    pads = [f for rec in recs for t in rec["truth"].values() for f in t.get("pad_forces_n", [])]
    assert pads and all(abs(f - pads_n) <= PAD_FORCE_TOLERANCE * pads_n for f in pads)
    assert all(set(rec["truth"]) == {"material"} for rec in recs)
