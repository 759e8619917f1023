"""Threshold sweeps end to end: config, analysis against scalar rules, resume after kill -9, Dask = local."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from vgrasp.config import GraspConfig
from vgrasp.errors import InputError
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import ObjectProps, evaluate
from vgrasp.runner import RunStore, SerialExecutor, read_status
from vgrasp.sweep import SweepConfig, best_json, build_tasks, load_sweep_config, run_sweep, sweep_config_from_dict
from vgrasp.validate.metrics import agreement, best_setting

TINY = """
name = "tiny"
objects = ["sphere", "pepper_shaker"]
candidates = {n}
seed = 3
batch = 1
physics_friction = ["material", 0.3]
[grid]
angle_deg = [60.0, 90.0, 120.0]
pairing = ["all-pairs", "opposition"]
friction = [0.2, 0.5, 0.9]
finger_force = [2.0, 5.0]
angle_mode = ["fixed", "coulomb"]
[protocol]
hold_s = 0.1
axes = "z"
"""


def _config(tmp_path: Path, n: int = 3) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.format(n=n))
    return p


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    """The uninterrupted in-process run every other path is compared with."""
    d = tmp_path_factory.mktemp("sweep")
    cfg = load_sweep_config(_config(d, 8))
    with SerialExecutor() as ex:
        res = run_sweep(cfg, d / "out", ex, plots=True)
    with RunStore.open_existing(d / "out") as store:
        texts = store.result_texts()
    return cfg, res, texts, d


def test_config_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\nobjects = ["box"]\ncandidates = 2\nbogus = 1\n')
    with pytest.raises(InputError, match="bad.toml: unknown sweep keys"):
        load_sweep_config(p)
    p.write_text('name = "x"\nobjects = ["box"]\ncandidates = 2\n[grid]\npairing = ["sideways"]\n')
    with pytest.raises(InputError, match="pairing"):
        load_sweep_config(p)
    p.write_text('name = "x"\nobjects = ["box"]\ncandidates = 2\n[grid]\nangle_mode = ["wedge"]\n')
    with pytest.raises(InputError, match="angle_mode"):
        load_sweep_config(p)
    with pytest.raises(ValueError, match="physics_friction"):
        SweepConfig(name="x", objects=("box",), candidates=1, physics_friction=("wet",))


def test_tasks_are_batched_and_keyed_deterministically(tmp_path):
    cfg = load_sweep_config(_config(tmp_path, 3))
    keys = [t.key for t in build_tasks(cfg)]
    assert keys == ["sphere/0-0", "sphere/1-1", "sphere/2-2", "pepper_shaker/0-0", "pepper_shaker/1-1",
                    "pepper_shaker/2-2"]
    default = sweep_config_from_dict({"name": "d", "objects": ["box"], "candidates": 40})
    n = default.batch_size()
    assert 1 <= n and n * default.per_candidate_s() <= 0.6  # tasks of a few hundred ms


@pytest.mark.slow
def test_analysis_matches_the_scalar_rules(serial_run):
    cfg, res, _, d = serial_run
    assert res.done == res.total == 16
    a = res.analysis
    assert set(a["groups"]) == {"rubber", "rubber@0.3", "beech", "beech@0.3", "all", "all@0.3"}
    recs = [json.loads(line) for line in (d / "out" / "candidates.jsonl").read_text().splitlines()]
    recs = [r for r in recs if r["candidate"] is not None]
    grid = cfg.grid.settings()
    # every group's best setting, recomputed candidate by candidate with the scalar rule engine
    for g, info in a["groups"].items():
        b = info["best"]
        label = "material" if "@" not in g else repr(0.3)
        rows = [r for r in recs if info["material"] in (r["material"], "all")]
        verdicts, truth = [], []
        for r in rows:
            cfg_r = GraspConfig(angle_deg=b["angle_deg"], pairing=b["pairing"], finger_force=b["finger_force"],
                                angle_mode=b["angle_mode"])
            ex = evaluate(finger_contacts_from_dict(r["contacts"]), ObjectProps(r["mass"], b["friction"]), cfg_r)
            verdicts.append(ex.grasped)
            truth.append(r["truth"][label]["stable"])
        m = agreement(np.array(verdicts), np.array(truth))
        assert info["candidates"] == len(rows) and info["stable"] == sum(truth)
        assert b["f1"] == pytest.approx(float(m.f1[0]))
        assert b["precision"] == pytest.approx(float(m.precision[0]))
        assert b["recall"] == pytest.approx(float(m.recall[0]))
    assert len(grid) == 72 == len(cfg.grid)
    assert sorted(set(grid.angle_mode())) == ["coulomb", "fixed"]
    assert [grid.setting(i)["angle_mode"] for i in range(len(grid))] == list(grid.angle_mode())
    best = best_json(a)
    for g, b in best.items():
        assert {"angle_deg", "pairing", "friction", "f1", "precision", "recall"} <= set(b)
    for name in ("metrics.csv", "summary.json", "f1_rubber.png", "pr_beech@0.3.png"):
        assert (d / "out" / name).is_file(), name


@pytest.mark.slow
def test_kill_minus_9_then_resume_gives_exactly_the_uninterrupted_rows(serial_run, tmp_path):
    cfg, _, texts, d = serial_run
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "vgrasp", "sweep", str(d / "tiny.toml"), "--out", str(out), "--workers", "1",
           "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        done = 0
        while time.monotonic() < deadline:
            if (out / "results.sqlite").exists():
                try:
                    done = read_status(out)["done"]
                except Exception:
                    done = 0
                if done >= 3:
                    break
            time.sleep(0.05)
        assert 3 <= done < 16, done
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool worker, mid-run
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    before = read_status(out)
    assert before["done"] < before["total"] == 16
    with SerialExecutor() as ex:
        res = run_sweep(cfg, out, ex, plots=False)
    assert res.done == 16 and res.computed == 16 - before["done"]  # nothing computed twice
    with RunStore.open_existing(out) as store:
        assert store.result_texts() == texts
        assert store.integrity_check() == "ok"


@pytest.mark.dask
def test_dask_cluster_gives_the_local_rows(serial_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    from vgrasp.runner import DaskExecutor

    cfg, _, texts, _ = serial_run
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster.scheduler_address) as ex:
            res = run_sweep(cfg, tmp_path / "dask", ex, plots=False)
    assert res.done == 16
    with RunStore.open_existing(tmp_path / "dask") as store:
        assert store.result_texts() == texts


@pytest.mark.slow
def test_cli_json_and_status(serial_run, tmp_path):
    cfg, _, texts, d = serial_run
    env = {**os.environ}
    out = d / "out"  # already complete: the CLI resumes, computes nothing, analyses and reports
    r = subprocess.run([sys.executable, "-m", "vgrasp", "sweep", str(d / "tiny.toml"), "--out", str(out), "--workers",
                        "0", "--json", "--no-plots"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["out"] == str(out) and obj["tasks"] == {"total": 16, "done": 16}
    assert set(obj["best"]) == {"rubber", "rubber@0.3", "beech", "beech@0.3"}
    assert set(obj["pooled"]) == {"all", "all@0.3"}
    assert set(obj["default"]) == set(obj["best"]) | set(obj["pooled"])
    for g, dflt in obj["default"].items():
        assert {"f1", "precision", "recall", "accuracy"} <= set(dflt), g
    assert obj["computed"] == 0
    r = subprocess.run([sys.executable, "-m", "vgrasp", "sweep", "--status", str(out), "--json"],
                       capture_output=True, text=True, timeout=60)
    st_ = json.loads(r.stdout)
    assert st_["tasks"] == {"total": 16, "done": 16}
    r = subprocess.run([sys.executable, "-m", "vgrasp", "sweep", str(tmp_path / "missing.toml")],
                       capture_output=True, text=True, timeout=60)
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]  # pybullet's import banner
    assert r.returncode == 2 and len(lines) == 1 and "missing.toml" in lines[0] and r.stdout == ""


@pytest.mark.slow
def test_default_is_the_shipped_configuration_judged_by_the_engine(serial_run):
    """Each group's "default" = the scalar engine with GraspConfig() at each candidate's μ, counted
    against physics (not the nearest grid point)."""
    from vgrasp.config import GraspConfig
    from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
    from vgrasp.rules import ObjectProps, evaluate
    from vgrasp.sweep import unbatch
    from vgrasp.units import GRAVITY as G

    cfg, res, _, d = serial_run
    with RunStore.open_existing(d / "out") as store:
        recs = [r for r in unbatch(store.results()) if r.get("candidate") is not None]
    for g, info in res.analysis["groups"].items():
        label = g.split("@")[1] if "@" in g else "material"
        mine = [r for r in recs if info["material"] == "all" or r["material"] == info["material"]]
        tp = fp = fn = tn = 0
        for r in mine:
            t = r["truth"][label]
            ok = evaluate(finger_contacts_from_dict(r["contacts"]), ObjectProps(r["mass"], friction=t["friction"],
                          material=r["material"]), GraspConfig(), disturbance=(0.0, 0.0, -r["mass"] * G)).grasped
            tp += ok and t["stable"]
            fp += ok and not t["stable"]
            fn += (not ok) and t["stable"]
            tn += (not ok) and not t["stable"]
        assert (info["default"]["tp"], info["default"]["fp"], info["default"]["fn"], info["default"]["tn"]) == \
            (tp, fp, fn, tn), g


@pytest.mark.slow
@given(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=1, max_size=40))
def test_agreement_counts_and_conventions(pairs):
    v = np.array([p[0] for p in pairs])
    t = np.array([p[1] for p in pairs])
    a = agreement(v, t)
    tp, fp, fn = int(np.sum(v & t)), int(np.sum(v & ~t)), int(np.sum(~v & t))
    assert int(a.tp[0]) == tp and int(a.fp[0]) == fp and int(a.fn[0]) == fn
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    assert a.precision[0] == pytest.approx(p) and a.recall[0] == pytest.approx(r)
    assert a.f1[0] == pytest.approx(2 * p * r / (p + r) if p + r else 0.0)
    assert a.accuracy[0] == pytest.approx(float(np.mean(v == t)))


def test_best_setting_prefers_f1_then_accuracy():
    truth = np.array([True, False, False, False])
    verdicts = np.array([[True, True, False], [False, True, False], [False, False, False], [False, False, False]])
    assert best_setting(agreement(verdicts, truth)) == 0
    assert best_setting(agreement(np.zeros((4, 2), bool), np.zeros(4, bool))) == 0


@pytest.mark.slow
def test_summary_flags_star_and_pooled_print(serial_run, tmp_path, monkeypatch, capsys):
    """A best that accepts nothing (or has no stable candidate) is no recommendation; the F1 plot's star is
    the printed best (one tie rule); the printed summary includes the pooled groups."""
    import vgrasp.validate.plots as plots
    from vgrasp.cli import main
    from vgrasp.config import friction_angle_deg
    from vgrasp.sweep import analyse, unbatch

    cfg, res, _, d = serial_run
    for g, info in res.analysis["groups"].items():
        b = info["best"]
        assert b["supported"] == (info["stable"] > 0 and b["accepted"] > 0), g
    stars = {}
    real = plots.f1_heatmap

    def spy(path, angles, frictions, f1, title, physical_friction=None, best=None, theta_crit=None):
        stars[Path(path).name] = (np.asarray(f1), best, list(angles), list(frictions))
        assert theta_crit is friction_angle_deg  # the best θ drawn against Coulomb's θ_crit(μ)
        return real(path, angles, frictions, f1, title, physical_friction, best=best, theta_crit=theta_crit)

    monkeypatch.setattr(plots, "f1_heatmap", spy)
    with RunStore.open_existing(d / "out") as store:
        recs = unbatch(store.results())
    a = analyse(cfg, recs, tmp_path / "re", plots=True)
    for g, info in a["groups"].items():
        safe = "".join(ch if ch.isalnum() or ch in "-_@." else "_" for ch in g)
        f1, (i, j), angles, frictions = stars[f"f1_{safe}.png"]
        assert (angles[i], frictions[j]) == (info["best"]["angle_deg"], info["best"]["friction"])
        assert f1[i, j] == pytest.approx(f1.max()) and f1[i, j] == pytest.approx(info["best"]["f1"])
    assert main(["sweep", str(d / "tiny.toml"), "--out", str(d / "out"), "--workers", "0", "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "pooled" in text and "             all:" in text and "         all@0.3:" in text


def test_grid_sweeps_the_torque_rule_without_repeating_torque_off(tmp_path):
    p = tmp_path / "t.toml"
    base = 'name = "t"\nobjects = ["sphere"]\ncandidates = 1\n[grid]\nangle_deg = [90.0]\nfriction = [0.5]\n'
    p.write_text(base + "torque = [false, true]\ntorque_pad_radius_m = [0.005, 0.01]\ntorque_swing_m = [0.0, 0.01]\n")
    g = load_sweep_config(p).grid
    s = g.settings()
    # 2 pairings x 3 forces x (torque off once + on x 2 radii x 2 swings)
    assert len(g) == len(s) == 6 * 5 and int(s.torque.sum()) == 24
    assert {(s.setting(i)["torque_pad_radius_m"], s.setting(i)["torque_swing_m"]) for i in np.nonzero(s.torque)[0]} \
        == {(0.005, 0.0), (0.005, 0.01), (0.01, 0.0), (0.01, 0.01)}
    plain = load_sweep_config(_write(tmp_path, base)).grid
    assert not plain.sweeps_torque and plain.torque == (False,) and len(plain.settings()) == 6
    for bad in ("torque = [1]", "torque = [true, true]", "torque_pad_radius_m = [0.0]", "torque_swing_m = [-0.01]"):
        with pytest.raises(InputError, match=bad.split(" ")[0]):
            load_sweep_config(_write(tmp_path, base + bad + "\n"))


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "g.toml"
    p.write_text(text)
    return p


@pytest.mark.slow
def test_analysis_sweeps_the_torque_rule(serial_run, tmp_path):
    """A grid with torque = [false, true]: the torque-off settings score as the plain grid's, the best
    setting and every row name the torque values, and the best is what the scalar engine (the
    object's own com) scores."""
    import csv
    from dataclasses import replace

    from vgrasp.objects import ObjectGeometry, resolve_object
    from vgrasp.sweep import analyse, pooled_json, unbatch

    cfg, res, texts, _ = serial_run
    recs = unbatch([json.loads(t) for _, t in texts])  # the stored rows (the folder is reused by other tests)
    grid = replace(cfg.grid, torque=(False, True), torque_pad_radius_m=(0.005, 0.02), torque_swing_m=(0.0, 0.01))
    tcfg = replace(cfg, grid=grid)
    a = analyse(tcfg, recs, tmp_path / "out", plots=True)
    analyse(cfg, recs, tmp_path / "plain", plots=False)
    assert a["settings"] == 5 * res.analysis["settings"] == len(grid)
    for g, info in a["groups"].items():
        b = info["best"]
        assert {"torque", "torque_pad_radius_m", "torque_swing_m"} <= set(b) and b["f1"] >= \
            res.analysis["groups"][g]["best"]["f1"]
        # the plain grid's keys keep their values and order; the torque keys come after them
        assert list(b)[:len(res.analysis["groups"][g]["best"])] == list(res.analysis["groups"][g]["best"])
    for b in list(best_json(a).values()) + list(pooled_json(a).values()):
        assert {"torque", "torque_pad_radius_m", "torque_swing_m"} <= set(b)
    rows = list(csv.DictReader((tmp_path / "out" / "metrics.csv").open()))
    old = list(csv.DictReader((tmp_path / "plain" / "metrics.csv").open()))
    assert [r for r in rows if r["torque"] == "False"] == old
    # the pooled best with the torque rule on, recomputed candidate by candidate by the scalar engine
    on = [i for i in range(len(grid.settings())) if grid.settings().torque[i]]
    f1 = np.array(a["groups"]["all"]["best"]["f1"])
    s = grid.settings().setting(on[len(on) // 2])
    live = [r for r in recs if r["candidate"] is not None]
    coms = {n: tuple(ObjectGeometry.from_spec(resolve_object(n)).com) for n in {r["object"] for r in live}}
    verdicts = [evaluate(finger_contacts_from_dict(r["contacts"]), ObjectProps(r["mass"], s["friction"],
                                                                               com=coms[r["object"]]),
                         GraspConfig(**s)).grasped for r in live]
    m = agreement(np.array(verdicts), np.array([r["truth"]["material"]["stable"] for r in live]))
    row = next(r for r in rows if r["group"] == "all" and all(
        str(s[k]) == r[k] for k in ("angle_deg", "pairing", "friction", "finger_force", "angle_mode", "torque",
                                    "torque_pad_radius_m", "torque_swing_m")))
    assert int(row["tp"]) == int(m.tp[0]) and int(row["fp"]) == int(m.fp[0])
    assert float(row["f1"]) == pytest.approx(float(m.f1[0])) and float(row["f1"]) <= f1


# -- the physics squeeze on the sweep grid --------------------------------------------------------------
def test_physics_squeeze_is_validated_and_absent_from_the_resume_key_when_not_swept(tmp_path):
    base = 'name = "x"\nobjects = ["box"]\ncandidates = 2\n'
    for bad in ("physics_squeeze = [0.0]", "physics_squeeze = [2.0, 2.0]", "physics_squeeze = [true]",
                "physics_squeeze = [40.0]",  # beyond the pads' measured MAX_SQUEEZE_N
                'physics_squeeze = [3.0]\n[protocol]\nsqueeze = "motors"'):
        with pytest.raises(InputError, match="physics_squeeze"):
            load_sweep_config(_write(tmp_path, base + bad + "\n"))
    plain = load_sweep_config(_write(tmp_path, base))
    assert "physics_squeeze" not in plain.manifest() and "physics_squeeze" not in plain.setup()
    assert plain.truth_labels() == [("material", None)]
    swept = load_sweep_config(_write(tmp_path, base + "physics_friction = ['material', 0.3]\n"
                                     "physics_squeeze = [2.5, 5.0]\n"))
    # the protocol's own 5 N keeps the plain labels; 2.5 N is appended to them
    assert swept.truth_labels() == [("material@2.5N", 2.5), ("0.3@2.5N", 2.5), ("material", None), ("0.3", None)]
    assert swept.setup()["physics_squeeze"] == [2.5, None]
    assert swept.per_candidate_s() > plain.per_candidate_s()
    # the protocol's own squeeze alone is the plain sweep: same resume key, plain labels
    alone = load_sweep_config(_write(tmp_path, base + "physics_squeeze = [5.0]\n"))
    assert alone.manifest() == plain.manifest() and alone.truth_labels() == plain.truth_labels()
    # forces (or μ) that differ but would print alike are refused, not merged into one group
    with pytest.raises(InputError, match="print alike"):
        load_sweep_config(_write(tmp_path, base + "physics_friction = [0.3, 0.30000000001]\n"))
    close = load_sweep_config(_write(tmp_path, base + "physics_squeeze = [2.5, 2.5000001]\n"))
    assert [k for k, _ in close.truth_labels()] == ["material@2.5N", "material@2.5000001N"]


@pytest.mark.slow
def test_sweep_over_the_physics_squeeze_presses_each_force_and_groups_by_it(tmp_path):
    """A second squeeze runs every candidate again pressing that force (measured back per pad), and
    the analysis scores it as its own groups; the protocol's own squeeze gives the groups and records
    of the sweep without the key."""
    from vgrasp.validate.physics_truth import PAD_FORCE_TOLERANCE

    text = TINY.format(n=2).replace('physics_friction = ["material", 0.3]',
                                    'physics_friction = ["material", 0.3]\nphysics_squeeze = [2.5, 5.0]')
    sq = load_sweep_config(_write(tmp_path, text))
    plain = load_sweep_config(_write(tmp_path, TINY.format(n=2)))
    with SerialExecutor() as ex:
        a = run_sweep(sq, tmp_path / "sq", ex, plots=False).analysis
        b = run_sweep(plain, tmp_path / "plain", ex, plots=False).analysis
    recs = [json.loads(line) for line in (tmp_path / "sq" / "candidates.jsonl").open()]
    olds = [json.loads(line) for line in (tmp_path / "plain" / "candidates.jsonl").open()]
    pads = []
    for r, o in zip(recs, olds):
        if r["candidate"] is None:
            continue
        assert set(r["truth"]) == {"material", "0.3", "material@2.5N", "0.3@2.5N"}
        for key in ("material", "0.3"):
            assert r["truth"][key] == o["truth"][key]
            assert r["truth"][key + "@2.5N"]["squeeze_n"] == 2.5
            assert r["truth"][key + "@2.5N"]["friction"] == r["truth"][key]["friction"]
            pads += r["truth"][key + "@2.5N"].get("pad_forces_n", [])
    assert pads and np.all(np.abs(np.array(pads) - 2.5) <= PAD_FORCE_TOLERANCE * 2.5)
    for g, info in b["groups"].items():  # the 5 N groups are the sweep without the key, plus the force
        assert {k: v for k, v in a["groups"][g].items() if k != "physical_squeeze"} == info
        assert a["groups"][g]["physical_squeeze"] == 5.0
    at = {g: info for g, info in a["groups"].items() if g.endswith("@2.5N")}
    assert set(at) == {g + "@2.5N" for g in b["groups"]}
    assert all(info["physical_squeeze"] == 2.5 for info in at.values())
    assert {k for k in best_json(a)} == {g for g, i in a["groups"].items() if i["material"] != "all"}


@given(mu=st.one_of(st.just("material"), st.floats(0, 10, allow_nan=False)),
       squeeze=st.one_of(st.none(), st.floats(1e-3, 1e3, allow_nan=False)))
def test_truth_labels_read_back(mu, squeeze):
    """A physics outcome's key names its μ and squeeze exactly: split_truth_label inverts truth_label,
    and the group name of the key carries a squeeze that reads back to the same force."""
    from vgrasp.sweep import group_name
    from vgrasp.validate.pipeline import friction_label, split_truth_label, truth_label

    key = truth_label(mu, squeeze)
    assert split_truth_label(key) == (friction_label(mu), squeeze)
    g = group_name("wood", key)
    assert g.startswith("wood") and (squeeze is None) == (not g.endswith("N"))
    if squeeze is not None:
        assert float(g.rsplit("@", 1)[1][:-1]) == squeeze


def test_a_key_that_is_not_a_physics_outcome_is_refused():
    from vgrasp.validate.pipeline import split_truth_label

    with pytest.raises(ValueError, match="not a physics outcome key"):
        split_truth_label("0.3@fast")
