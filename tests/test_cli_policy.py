"""The one CLI policy, tested once per command: every kind of bad input is exit 2, exactly one stderr
line, within 5 s, and leaves nothing behind (in-process through vgrasp.cli.main)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import recording
from vgrasp.cli import build_parser, main
from vgrasp.cli import policy

#: The budget of one refused command line (the issue's target).
MAX_S = 5.0
#: A path no process may create, not even root.
UNWRITABLE = "/proc/vgrasp-policy-test/out"
REC = "{REC}"  # the shared grab recording (right hand only)
IN = "{IN}"  # the folder of prepared inputs

#: (command, kind, argv, a substring the one line must contain). Kinds are the issue's list; each command
#: has the ones it has an input for.
CASES = [
    ("assess", "missing input", ["assess", "nofile.csv"], "nofile.csv: no such file"),
    ("assess", "unwritable out", ["assess", f"{IN}/trials.csv", "--plot", f"{UNWRITABLE}.png"], "vgrasp-policy-test"),
    ("assess", "wrong type", ["assess", f"{IN}/trials.csv", "--error", "sideways"], "--error"),
    ("bench", "wrong type", ["bench", "--jsn"], "--jsn"),
    ("calibrate", "missing input", ["calibrate", "nofile.json"], "no such file"),
    ("calibrate", "unwritable out", ["calibrate", REC, "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("demo", "unwritable out", ["demo", "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("demo", "foreign out", ["demo", "--out", f"{IN}"], "not empty"),
    ("demo", "view flag without --view", ["demo", "--port", "8080"], "need --view"),
    ("gestures", "missing input", ["gestures", "nofile.json"], "no such file"),
    ("gestures", "unknown hand", ["gestures", REC, "--hand", "left"], "no left hand"),
    ("gestures", "wrong type", ["gestures", REC, "--hand", "up"], "--hand"),
    ("gestures", "typo'd config key", ["gestures", REC, "--config", f"{IN}/typo.toml"], "bogus_key"),
    ("grasps", "missing input", ["grasps", "box", "--poses", "nofile.jsonl"], "no such file"),
    ("grasps", "wrong type", ["grasps", "box", "--n", "many"], "--n"),
    ("grasps", "out of range", ["grasps", "box", "--n", "0"], "--n"),
    ("grasps", "negative seed", ["grasps", "box", "--seed", "-1"], "--seed"),
    ("grasps", "unwritable out", ["grasps", "box", "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("grasps", "typo'd config key", ["grasps", "box", "--config", f"{IN}/typo.toml"], "bogus_key"),
    ("grasps", "typo'd object", ["grasps", "nosuchobj"], "nosuchobj"),
    ("live", "wrong type", ["live", "--seconds", "soon"], "--seconds"),
    ("live", "out of range", ["live", "--seconds", "0"], "--seconds"),
    ("live", "unknown scene", ["live", "--scene", "nosuchscene"], "nosuchscene"),
    ("live", "unwritable out", ["live", "--record", UNWRITABLE], "vgrasp-policy-test"),
    ("live", "out of range port", ["live", "--view", "--port", "70000"], "--port"),
    ("live", "half a certificate", ["live", "--view", "--tls-cert", REC], "--tls-key"),
    ("live", "view flag without --view", ["live", "--host", "0.0.0.0"], "need --view"),
    ("record", "missing input", ["record", "--from", "nofile.json", "--out", "o.vgrasp"], "no such file"),
    ("record", "wrong type", ["record", "--from", REC, "--out", "o.vgrasp", "--frames", "x"], "--frames"),
    ("record", "out of range", ["record", "--from", REC, "--out", "o.vgrasp", "--frames", "0"], "--frames"),
    ("record", "unwritable out", ["record", "--from", REC, "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("render demo", "wrong type", ["render", "demo", "--every", "x"], "--every"),
    ("render demo", "out of range", ["render", "demo", "--fov", "200"], "--fov"),
    ("render demo", "unwritable out", ["render", "demo", "--out", f"{UNWRITABLE}.mp4"], "vgrasp-policy-test"),
    ("render demo", "unknown video suffix", ["render", "demo", "--out", "v.mkv"], ".mp4 or .avi"),
    ("render replay", "missing input", ["render", "replay", "nofile.json"], "no such file"),
    ("render replay", "unknown hand", ["render", "replay", REC, "--hand", "left"], "no left hand"),
    ("render grasps", "negative seed", ["render", "grasps", "box", "--seed", "-1"], "--seed"),
    ("render grasps", "out of range", ["render", "grasps", "box", "--candidates", "-3"], "--candidates"),
    ("render grasps", "typo'd object", ["render", "grasps", "nosuchobj", "--out", "g.mp4"], "nosuchobj"),
    ("render shoot", "negative seed", ["render", "shoot", "--seed", "-1"], "--seed"),
    ("render shoot", "typo'd config key", ["render", "shoot", f"{IN}/typo.toml"], "bogus_key"),
    ("render fov-curve", "out of range", ["render", "fov-curve", "--seconds", "0"], "--seconds"),
    ("render fov-curve", "unwritable out", ["render", "fov-curve", "--out", f"{UNWRITABLE}.png"], "vgrasp-policy-test"),
    ("replay", "missing input", ["replay", "nofile.json"], "no such file"),
    ("replay", "unknown hand", ["replay", REC, "--hand", "left"], "no left hand"),
    ("replay", "wrong type", ["replay", REC, "--hand", "both"], "--hand"),
    ("replay", "out of range port", ["replay", REC, "--view", "--port", "-1"], "--port"),
    ("replay", "missing certificate", ["replay", REC, "--view", "--tls-cert", "nocert.pem", "--tls-key", REC], "nocert.pem"),
    ("replay", "unwritable export", ["replay", REC, "--export-html", f"{UNWRITABLE}.html"], "vgrasp-policy-test"),
    ("replay", "export not html", ["replay", REC, "--export-html", "run.png"], ".html"),
    ("replay", "view flag without --view", ["replay", REC, "--port", "8080"], "need --view"),
    ("replay", "linger without --view", ["replay", REC, "--linger", "5"], "--linger need --view"),
    ("replay", "negative linger", ["replay", REC, "--view", "--linger", "-1"], "--linger"),
    ("rules check", "missing input", ["rules", "check", "nofile.json"], "no such file"),
    ("rules check", "wrong type", ["rules", "check", f"{IN}/case.json", "--angle", "wide"], "--angle"),
    ("rules check", "out of range", ["rules", "check", f"{IN}/case.json", "--angle", "200"], "--angle"),
    ("rules check", "typo'd config key", ["rules", "check", f"{IN}/case.json", "--config", f"{IN}/typo.toml"],
     "bogus_key"),
    ("rules check", "unknown preset", ["rules", "check", f"{IN}/case.json", "--config", "seed002"], "seed002"),
    ("shoot", "missing input", ["shoot", "nofile.toml"], "no such file"),
    ("shoot", "wrong type", ["shoot", "--shots", "ten"], "--shots"),
    ("shoot", "out of range", ["shoot", "--subjects", "0"], "--subjects"),
    ("shoot", "negative seed", ["shoot", "--seed", "-1"], "--seed"),
    ("shoot", "unknown hand", ["shoot", "--input", REC, "--hand", "left", "--out", "s"], "left"),
    ("shoot", "unwritable out", ["shoot", "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("shoot", "typo'd config key", ["shoot", f"{IN}/typo.toml"], "bogus_key"),
    ("sweep", "missing input", ["sweep", "nofile.toml"], "no such file"),
    ("sweep", "wrong type", ["sweep", f"{IN}/sweep.toml", "--workers", "two"], "--workers"),
    ("sweep", "negative seed", ["sweep", f"{IN}/sweep_seed.toml"], "seed"),
    ("sweep", "unwritable out", ["sweep", f"{IN}/sweep.toml", "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("sweep", "typo'd config key", ["sweep", f"{IN}/typo.toml"], "bogus_key"),
    ("sweep", "typo'd object", ["sweep", f"{IN}/sweep_obj.toml", "--out", "sw"], "nosuchobj"),
    ("tabletop", "missing input", ["tabletop", "--config", "nofile.toml"], "no such file"),
    ("tabletop", "wrong type", ["tabletop", "--trials", "few"], "--trials"),
    ("tabletop", "out of range", ["tabletop", "--trials", "1"], "--trials"),
    ("tabletop", "negative seed", ["tabletop", "--seed", "-1"], "--seed"),
    ("tabletop", "unwritable out", ["tabletop", "--out", UNWRITABLE], "vgrasp-policy-test"),
    ("tabletop", "typo'd config key", ["tabletop", "--config", f"{IN}/typo.toml"], "bogus_key"),
    ("tabletop", "typo'd object", ["tabletop", "--object", "nosuchobj"], "nosuchobj"),
]

SWEEP = """name = "policy"
objects = ["sphere"]
candidates = 1
[grid]
angle_deg = [90.0]
pairing = ["all-pairs"]
friction = [0.5]
finger_force = [5.0]
[protocol]
hold_s = 0.1
axes = "x"
"""


def _leaves(parser, prefix=()):
    """(command words, parser) of every runnable (sub)command."""
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                yield from _leaves(sub, prefix + (name,))
            return
    if prefix:
        yield prefix, parser


def _options(parser) -> dict:
    return {s: a for a in parser._actions for s in a.option_strings}


def _generic_cases():
    """For every command, whatever it is: an unknown flag, and the shared flags' rules where it has them."""
    out = []
    for words, parser in _leaves(build_parser()):
        name = " ".join(words)
        opts = _options(parser)
        out.append((name, "unknown flag", [*words, "--no-such-flag"], ": error: "))  # or a missing argument first
        if "--seed" in opts:
            out.append((name, "negative seed (shared flag)", [*words, "--seed", "-1"], "--seed"))
        if "--hand" in opts:
            out.append((name, "bad --hand (shared flag)", [*words, "--hand", "middle"], "--hand"))
    return out


@pytest.fixture
def inputs(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    (d / "typo.toml").write_text("bogus_key = 1\n")
    (d / "trials.csv").write_text("mode,t,e,s\na,1,1,1\na,2,2,0\nb,1,1,1\nb,3,1,1\n")
    (d / "case.json").write_text(json.dumps({"object": {"mass": 0.1}, "contacts": [
        {"finger": "thumb", "position": [0, 0, 0], "normal": [1, 0, 0]}]}))
    (d / "sweep.toml").write_text(SWEEP)
    (d / "sweep_obj.toml").write_text(SWEEP.replace('["sphere"]', '["sphere", "nosuchobj"]'))
    (d / "sweep_seed.toml").write_text(SWEEP.replace("candidates = 1", "candidates = 1\nseed = -1"))
    return d


def _tree(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*")}


def _run_refused(argv, inputs, tmp_path, monkeypatch, capfd):
    """Run one refused command line; returns (code, stderr lines, stdout, seconds)."""
    rec = str(recording("grab.json.lz"))
    argv = [a.replace(REC, rec).replace(IN, str(inputs)) for a in argv]
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    before = _tree(tmp_path)
    capfd.readouterr()
    t0 = time.perf_counter()
    code = main(argv)
    dt = time.perf_counter() - t0
    cap = capfd.readouterr()
    assert _tree(tmp_path) == before, f"left behind: {sorted(_tree(tmp_path) - before)}"
    return code, cap.err.splitlines(), cap.out, dt


TIMES: dict[str, float] = {}


@pytest.mark.slow
@pytest.mark.parametrize("command,kind,argv,expect", CASES + _generic_cases(),
                         ids=[f"{c}: {k}" for c, k, _, _ in CASES + _generic_cases()])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(command, kind, argv, expect, inputs, tmp_path,
                                                          monkeypatch, capfd):
    code, err, out, dt = _run_refused(argv, inputs, tmp_path, monkeypatch, capfd)
    TIMES[f"{command}: {kind}"] = dt
    assert code == 2, (code, err)
    assert len(err) == 1, err
    assert err[0].startswith(f"vgrasp {command.split()[0]}") and ": error: " in err[0], err
    assert expect in err[0], err
    assert "Traceback" not in err[0] and out == ""
    assert dt < MAX_S, f"{dt:.2f} s"


def test_every_command_is_covered():
    """Each command has its own cases beyond the generic ones (a new command adds its line to CASES)."""
    have = {c for c, _, _, _ in CASES}
    leaves = {" ".join(w) for w, _ in _leaves(build_parser())}
    known_elsewhere = {"friction-check"}  # its own tests (tests/test_friction_check*.py) run the policy cases
    assert leaves - have <= known_elsewhere, sorted(leaves - have - known_elsewhere)


@pytest.mark.slow
def test_fixing_the_config_typo_then_rerunning_just_works(inputs, tmp_path, monkeypatch, capfd):
    """A typo'd object in a sweep config: exit 2 naming the file and the value, no store left; after the
    fix the same command runs (no "holds a different run")."""
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP.replace('["sphere"]', '["nosuchobj"]'))
    assert main(["sweep", str(cfg), "--out", "run", "--workers", "0", "--no-plots", "--json"]) == 2
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and "s.toml" in err[0] and "nosuchobj" in err[0]
    assert not (tmp_path / "run").exists()
    cfg.write_text(SWEEP)
    assert main(["sweep", str(cfg), "--out", "run", "--workers", "0", "--no-plots", "--json"]) == 0
    doc = json.loads(capfd.readouterr().out)
    assert doc["tasks"]["done"] == doc["tasks"]["total"] >= 1
    files = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert {"results.sqlite", "summary.json", "metrics.csv", policy.MARKER} <= set(files)
    # and the same command again resumes (nothing recomputed), as often as it is run, and keeps the run
    # (a second run used to delete every file its marker listed: the store and all results)
    for _ in range(2):
        assert main(["sweep", str(cfg), "--out", "run", "--workers", "0", "--no-plots", "--json"]) == 0
        again = json.loads(capfd.readouterr().out)
        assert again["computed"] == 0 and again["tasks"] == doc["tasks"] and again["best"] == doc["best"]
        assert sorted(p.name for p in (tmp_path / "run").iterdir()) == files


@pytest.mark.slow
def test_an_interrupt_while_the_sweep_writes_its_analysis_leaves_the_last_one_whole(tmp_path, monkeypatch, capfd):
    """The analysis files are staged and moved into place when the command finishes: a Ctrl-C in the
    middle of writing them (here: after metrics.csv and candidates.jsonl, in the plots) leaves the
    previous analysis byte for byte, and the store resumes."""
    import vgrasp.sweep as sweep

    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP)
    assert main(["sweep", str(cfg), "--out", "run", "--workers", "0", "--json"]) == 0
    capfd.readouterr()
    run = tmp_path / "run"
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and not p.name.startswith("results.sqlite")}
    assert {"metrics.csv", "candidates.jsonl", "summary.json"} <= set(before)

    def cut(config, grid, groups, out):
        (out / "f1_all.png").write_bytes(b"\x89PNG")  # a plot half-written where the analysis goes
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "_plots", cut)
    assert main(["sweep", str(cfg), "--out", "run", "--workers", "0", "--json"]) == policy.EXIT_INTERRUPTED
    assert "the run store keeps every finished task" in capfd.readouterr().err
    after = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and not p.name.startswith("results.sqlite")}
    assert after == before and not list(run.glob(policy.STAGING + "*"))


# -- outputs ---------------------------------------------------------------------------------------
def test_out_dir_refuses_foreign_replaces_own_and_fresh_clears(tmp_path):
    d = tmp_path / "o"
    od = policy.out_dir(d, "grasps")
    od.write_text("a.png", "1")
    od.write_text("b.png", "2")
    od.commit()
    assert sorted(p.name for p in d.iterdir()) == [".vgrasp-out.json", "a.png", "b.png"]
    od = policy.out_dir(d, "grasps")  # its own earlier output: replaced as a whole, no stale file
    od.write_text("c.png", "3")
    od.commit()
    assert sorted(p.name for p in d.iterdir()) == [".vgrasp-out.json", "c.png"]
    with pytest.raises(policy.InputError, match="not an earlier output of `vgrasp render demo`.*--fresh"):
        policy.out_dir(d, "render demo")
    (d / "mine.txt").write_text("keep")
    with pytest.raises(policy.InputError, match="mine.txt"):
        policy.out_dir(d, "grasps")
    od = policy.out_dir(d, "grasps", fresh=True)
    od.commit()
    assert [p.name for p in d.iterdir()] == [".vgrasp-out.json"]
    policy.finish_outputs(False)


def test_out_dir_failure_and_interrupt_leave_nothing_and_say_so(tmp_path):
    od = policy.out_dir(tmp_path / "new" / "o", "demo")
    od.write_text("x.png", "1")
    assert policy.finish_outputs(interrupted=True) == [f"{tmp_path / 'new' / 'o'}: not created"]
    assert not (tmp_path / "new").exists()
    f = policy.out_file(tmp_path / "v.mp4", keep_partial=True)
    f.partial.write_bytes(b"cut")
    (left,) = policy.finish_outputs(interrupted=True)
    assert "v.partial.mp4" in left and not (tmp_path / "v.mp4").exists()
    f = policy.out_file(tmp_path / "p.png")
    f.partial.write_bytes(b"x")
    assert policy.finish_outputs(interrupted=False) == [] and list(tmp_path.glob("p*")) == []


def test_fresh_clears_when_the_command_finishes_not_before(tmp_path):
    """--fresh on a folder with an earlier output: a run that fails or is interrupted leaves it as it
    was (and says "unchanged"); one that finishes replaces everything, other files and folders too."""
    d = tmp_path / "o"
    od = policy.out_dir(d, "grasps")
    od.write_text("a.png", "1")
    od.commit()
    (d / "notes.txt").write_text("mine")
    (d / "sub").mkdir()
    (d / "sub" / "x.png").write_text("2")
    before = sorted(p.relative_to(d).as_posix() for p in d.rglob("*"))
    od = policy.out_dir(d, "grasps", fresh=True)
    od.write_text("b.png", "3")
    assert policy.finish_outputs(interrupted=True) == [f"{d}: unchanged (1 partial file discarded)"]
    assert sorted(p.relative_to(d).as_posix() for p in d.rglob("*")) == before
    od = policy.out_dir(d, "grasps", fresh=True)
    policy.finish_outputs(interrupted=False)  # an error: the same
    assert sorted(p.relative_to(d).as_posix() for p in d.rglob("*")) == before
    od = policy.out_dir(d, "grasps", fresh=True)
    od.write_text("b.png", "3")
    od.commit()
    assert sorted(p.name for p in d.iterdir()) == [policy.MARKER, "b.png"]


def test_staging_is_per_process_and_a_killed_runs_is_removed(tmp_path):
    """A second command on the same folder never removes a running one's staged files; what a killed
    run left (its process gone, or the old single name) is removed."""
    d = tmp_path / "o"
    d.mkdir()
    alive = d / f"{policy.STAGING}-{os.getppid()}"  # a running process (pytest's parent)
    alive.mkdir()
    (alive / "a.png").write_text("staged by another run")
    dead = d / f"{policy.STAGING}-{2 ** 31 - 7}"  # no such process
    dead.mkdir()
    (d / policy.STAGING).mkdir()  # the name before staging was per process
    od = policy.out_dir(d, "grasps")  # staging folders are the policy's own: not foreign
    assert od.stage.name == f"{policy.STAGING}-{os.getpid()}"
    assert (alive / "a.png").is_file() and not dead.exists() and not (d / policy.STAGING).exists()
    od.write_text("b.png", "1")
    od.commit()
    assert sorted(p.name for p in d.iterdir()) == [policy.MARKER, alive.name, "b.png"]


def test_a_ctrl_c_while_the_commands_load_is_an_interrupt(monkeypatch, capsys):
    import vgrasp.cli as cli

    def slow_import():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", slow_import)
    assert cli.main(["grasps", "--help"]) == policy.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "vgrasp: interrupted\n"


def test_a_ctrl_c_that_an_import_would_swallow_still_interrupts(monkeypatch, capsys):
    """trimesh wraps optional imports in ``except BaseException``: a Ctrl-C arriving there used to be
    lost (the command ran on). It is held back while the commands load and raised afterwards."""
    import signal

    import vgrasp.cli as cli

    real = cli.build_parser

    def swallowing_import():
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        except BaseException:  # noqa: BLE001 - what the library does
            pass
        return real()

    monkeypatch.setattr(cli, "build_parser", swallowing_import)
    assert cli.main(["grasps", "--help"]) == policy.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "vgrasp: interrupted\n"


def test_fresh_never_clears_the_current_folder(tmp_path, monkeypatch):
    (tmp_path / "x").write_text("1")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(policy.InputError, match="will not clear"):
        policy.out_dir(".", "demo", fresh=True)
    assert (tmp_path / "x").exists()
    policy.finish_outputs(False)


@pytest.mark.slow
def test_render_png_folder_rerun_keeps_no_stale_frames(tmp_path, capfd):
    out = tmp_path / "frames"
    assert main(["render", "demo", "--out", str(out), "--max-frames", "60", "--every", "20", "--width", "64",
                 "--height", "48", "--json"]) == 0
    first = json.loads(capfd.readouterr().out)["rendered"]
    assert main(["render", "demo", "--out", str(out), "--max-frames", "20", "--every", "20", "--width", "64",
                 "--height", "48", "--json"]) == 0
    second = json.loads(capfd.readouterr().out)["rendered"]
    assert second < first
    assert len(list(out.glob("*.png"))) == second


# -- the small ones ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_broken_pipe_exits_quietly(tmp_path):
    """`vgrasp ... | head -1`: no "error: Broken pipe", no traceback."""
    case = tmp_path / "cases.json"
    one = {"object": {"mass": 0.1}, "contacts": [{"finger": "thumb", "position": [0, 0, 0], "normal": [1, 0, 0]}]}
    case.write_text(json.dumps({"cases": [dict(one, name=f"case {i}") for i in range(400)]}))
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    p = subprocess.run(f"{sys.executable} -m vgrasp rules check {case} | head -1", shell=True, env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.stdout.count("\n") == 1 and p.stderr == "", p.stderr


def test_rules_check_names_are_never_cut(tmp_path, capsys):
    case = tmp_path / "c.json"
    name = "a very long case name that is over twenty-four characters"
    case.write_text(json.dumps({"name": name, "object": {"mass": 0.1}, "contacts": [
        {"finger": "thumb", "position": [0, 0, 0], "normal": [1, 0, 0]}]}))
    assert main(["rules", "check", str(case)]) == 0
    assert capsys.readouterr().out.splitlines()[2].startswith(name + " ")


def test_seed_count_number_types():
    assert policy.seed("0") == 0 and policy.seed("12") == 12
    for bad in ("-1", "1.5", "x", ""):
        with pytest.raises(Exception):
            policy.seed(bad)
    assert policy.count(2)("2") == 2
    with pytest.raises(Exception, match=">= 2"):
        policy.count(2)("1")
    assert policy.number(0, open_min=True)("0.5") == 0.5
    for bad in ("0", "nan", "inf", "-1"):
        with pytest.raises(Exception):
            policy.number(0, open_min=True)(bad)


def test_readme_lists_every_command_and_the_shared_flags():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    for words, _ in _leaves(build_parser()):
        name = " ".join(words)
        assert f"`vgrasp {name}" in readme or f"`{name}" in readme, name
    for flag in ("--json", "--out", "--fresh", "--seed", "--hand", "--config", "--workers"):
        assert f"| `{flag}" in readme, flag


def test_gitignore_covers_default_outputs():
    text = (Path(__file__).resolve().parents[1] / ".gitignore").read_text().split()
    for default in ("/vgrasp-demo/", "/vgrasp-render/", "/hands-calibrated/", "/shoot-out/", "/sweeps/"):
        assert default in text, default
