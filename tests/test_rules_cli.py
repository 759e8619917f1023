"""`vgrasp rules check`: JSON contract, human table, exit codes."""
import json
from pathlib import Path

import pytest

from vgrasp.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "experiments" / "rules"
PINCH = {
    "name": "pinch",
    "object": {"mass": 0.1},
    "contacts": [
        {"finger": "thumb", "position": [-0.02, 0, 0], "normal": [-1, 0, 0]},
        {"finger": "index", "position": [0.02, 0, 0], "normal": [1, 0, 0]},
    ],
}


def run(capsys, *argv):
    code = main(["rules", "check", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path, doc, name="case.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_single_case_json_contract(tmp_path, capsys):
    code, out, err = run(capsys, write(tmp_path, PINCH), "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    (c,) = doc["cases"]
    assert c["name"] == "pinch" and c["grasped"] is True
    assert c["rule1"]["pass"] is True and c["rule2"]["pass"] is True
    assert c["rule2"]["min_angle_deg"] == pytest.approx(180.0)
    ad = c["anti_disturbance"]
    # default force 5 N per finger, default μ 0.5: 2 × 2.5 N against 0.981 N
    assert ad["pass"] is True and ad["resist_n"] == pytest.approx(5.0) and ad["disturbance_n"] == pytest.approx(0.981)
    assert isinstance(c["reasons"], list) and c["reasons"]


def test_flags_change_the_verdict(tmp_path, capsys):
    p = write(tmp_path, PINCH)
    _, out, _ = run(capsys, p, "--json", "--friction", "0.05")
    assert json.loads(out)["cases"][0]["anti_disturbance"]["pass"] is False  # 0.5 N < 0.981 N
    _, out, _ = run(capsys, p, "--json", "--finger-force", "0.5")
    assert json.loads(out)["cases"][0]["grasped"] is False
    _, out, _ = run(capsys, p, "--json", "--angle", "179.99")
    assert json.loads(out)["cases"][0]["rule2"]["pass"] is True
    # the object's own friction overrides --friction
    doc = dict(PINCH, object={"mass": 0.1, "friction": 0.5})
    _, out, _ = run(capsys, write(tmp_path, doc, "f.json"), "--json", "--friction", "0.05")
    assert json.loads(out)["cases"][0]["grasped"] is True


def test_later_rules_are_null_after_a_failure(tmp_path, capsys):
    doc = {"object": {"mass": 0.1}, "contacts": [
        {"finger": "index", "position": [0, 0, 0], "normal": [0, 1, 0]},
        {"finger": "middle", "position": [0.01, 0, 0], "normal": [0, 1, 0]},
        {"finger": "ring", "position": [0.02, 0, 0], "normal": [0, 1, 0]}]}
    _, out, _ = run(capsys, write(tmp_path, doc), "--json", "--collinear-area", "1e-6")
    c = json.loads(out)["cases"][0]
    assert c["rule1"]["pass"] is False and c["grasped"] is False
    assert c["rule2"]["pass"] is None and c["rule2"]["min_angle_deg"] is None
    assert c["anti_disturbance"] == {**c["anti_disturbance"], "pass": None, "resist_n": None, "disturbance_n": None}


def test_examples_and_table(capsys):
    code, out, _ = run(capsys, EXAMPLES / "cases.json")
    assert code == 0 and "grasped" in out and "Rule 1 failed" in out
    code, out, _ = run(capsys, EXAMPLES / "cases.json", "--json", "--pairing", "opposition", "--wrench")
    doc = json.loads(out)
    assert code == 0 and len(doc["cases"]) == 6
    verdicts = {c["name"]: c["grasped"] for c in doc["cases"]}
    assert verdicts["same side (Rule 2 fails)"] is False and verdicts["antipodal pinch"] is True


@pytest.mark.parametrize(
    "doc, needle",
    [
        ('{"object": ', "not valid JSON"),
        ({"object": {"mass": 0.1}, "contacts": [{"finger": "toe", "position": [0, 0, 0], "normal": [1, 0, 0]}]}, "toe"),
        ({"object": {"mass": 0.1}, "contacts": [{"finger": "thumb", "position": [0, 0, 0], "normal": [0, 0, 0]}]}, "unit"),
        ({"object": {"mass": 0.1}, "contacts": [{"finger": "thumb", "position": [0, 0, 0], "normal": [0, 0, 2]}]}, "unit"),
        ({"object": {"mass": -1}, "contacts": []}, "mass"),
        ({"object": {"mass": 0.1}, "contacts": [{"finger": "thumb", "position": [0, 0], "normal": [1, 0, 0]}]}, "3 numbers"),
        ({"object": {"mass": 0.1}, "contacts": [{"finger": "thumb", "position": [0, 0, 0], "normal": [1, 0, 0], "force": -2}]}, "force"),
        ('{"object": {"mass": NaN}, "contacts": []}', "NaN"),
        ({"cases": []}, "non-empty"),
    ],
)
def test_invalid_input_exits_2_with_one_line(tmp_path, capsys, doc, needle):
    code, out, err = run(capsys, write(tmp_path, doc), "--json")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and needle in err


def test_missing_file_and_bad_flag_value(tmp_path, capsys):
    code, _, err = run(capsys, tmp_path / "nope.json")
    assert code == 2 and "no such file" in err
    code, _, err = run(capsys, write(tmp_path, PINCH), "--angle", "200")
    assert code == 2 and "200" in err


def test_presets_by_name_seed001_refuses_side_by_side_fingers_the_default_accepts(tmp_path, capsys):
    # thumb against index and middle side by side on the opposite face: every finger has a partner
    # beyond 90° (the default's opposition pairing) but index and middle are 0° apart (seed001's all-pairs)
    doc = {"name": "tripod", "object": {"mass": 0.1}, "contacts": [
        {"finger": "thumb", "position": [-0.02, 0, 0], "normal": [-1, 0, 0]},
        {"finger": "index", "position": [0.02, 0.01, 0], "normal": [1, 0, 0]},
        {"finger": "middle", "position": [0.02, -0.01, 0], "normal": [1, 0, 0]}]}
    case = write(tmp_path, doc)
    verdict = {}
    for cfg in (None, "seed001", "pad-truth"):
        code, out, err = run(capsys, case, "--json", *(() if cfg is None else ("--config", cfg)))
        assert code == 0 and err == "", err
        (c,) = json.loads(out)["cases"]
        verdict[cfg] = (c["grasped"], c["rule2"]["pairing"], c["wrench"] is not None)
    assert verdict == {None: (True, "opposition", False), "seed001": (False, "all-pairs", False),
                       "pad-truth": (True, "opposition", True)}
