"""Shooting task: the engine-validated grasp, perfect aim, determinism, the CLI and its outputs."""
import numpy as np
import pytest

from vgrasp.tasks.shooting import ArmScene, ShootingConfig, nominal_palm2obj, run_trial


def test_perfect_aim_scores_ten():
    cfg = ShootingConfig(subjects=1, shots=1)
    arm = ArmScene(cfg)
    try:
        arm.mount(nominal_palm2obj(arm.tool), (0.0, 0.0))
        arm.sim.step(60)
        shot = arm.fire()
        assert shot.on_board and shot.ring == 10
    finally:
        arm.close()


def test_handle_trial_deterministic():
    cfg = ShootingConfig(subjects=1, shots=2, seed=3, max_operation_s=20.0)
    a = run_trial(cfg, 0, "handle")["shots"]
    b = run_trial(cfg, 0, "handle")["shots"]
    assert a == b


def test_gesture_grasp_attaches_through_the_engine_and_carries_to_the_flange():
    """The operator reaches, comes down on the upside-down gun and closes: the engine attaches it with
    Rules 1, 2 and anti-disturbance passing; the measured palm→gun transform is then the arm's
    flange→gun (in physics, after mounting), close to the designed grasp; the operation ends in a shot."""
    from vgrasp.arm.dh import rotation_error

    cfg = ShootingConfig(subjects=1, shots=1, seed=2, max_operation_s=20.0)
    trace = []
    rec = run_trial(cfg, 0, "gesture", trace=trace)["shots"][0]
    assert len(trace) == 1 and rec["grasp_s"] is not None and rec["grasp_s"] == pytest.approx(trace[0]["t"], abs=1e-5)
    ex = trace[0]["grasp"]["explain"]
    assert ex["grasped"] and ex["rule1"]["pass"] and ex["rule2"]["pass"] and ex["anti_disturbance"]["pass"]
    assert "thumb" in ex["fingers"]
    p2o = trace[0]["grasp"]["palm2obj"]
    measured = trace[0]["flange2obj_measured"]
    assert np.allclose(trace[0]["flange2obj"], p2o)
    assert np.linalg.norm(measured[:3, 3] - p2o[:3, 3]) < 1e-3
    assert np.linalg.norm(rotation_error(measured[:3, :3], p2o[:3, :3])) < 0.01
    arm = ArmScene(cfg)
    nominal = nominal_palm2obj(arm.tool)
    arm.close()
    assert np.linalg.norm(p2o[:3, 3] - nominal[:3, 3]) < 0.02  # the gun sat where it was designed to
    assert rec["time_s"] < cfg.max_operation_s and rec["on_board"]


def test_gesture_trial_deterministic():
    cfg = ShootingConfig(subjects=1, shots=2, seed=4, max_operation_s=20.0)
    a = run_trial(cfg, 0, "gesture")["shots"]
    b = run_trial(cfg, 0, "gesture")["shots"]
    assert a == b and all(s["grasp_s"] is not None for s in a)


def _shoot(tmp_path, name, *extra):
    import io
    import json
    from contextlib import redirect_stdout

    from vgrasp.cli import main

    out = tmp_path / name
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["shoot", "--subjects", "2", "--shots", "1", "--seed", "5", "--out", str(out), "--json", *extra])
    assert code == 0
    return out, json.loads(buf.getvalue())


def test_cli_outputs_json_shape_and_workers_identical(tmp_path):
    out, js = _shoot(tmp_path, "w1", "--mode", "both", "--workers", "1")
    assert js["out"] == str(out) and isinstance(js["realtime_factor"], float) and js["realtime_factor"] > 0
    assert set(js["modes"]) == {"gesture", "handle"}
    for m in js["modes"].values():
        assert set(m) >= {"mean_time_s", "mean_ring", "shots"} and m["shots"] == 2
        assert isinstance(m["mean_time_s"], float) and isinstance(m["mean_ring"], float)
    for f in ("shots.csv", "table_gesture.md", "table_handle.csv", "fig_time.png", "fig_rings.png", "target.png",
              "results.sqlite"):
        assert (out / f).is_file(), f
    rows = (out / "shots.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 and rows[0].startswith("subject,mode,index,time_s,ring,hit_x,hit_y")
    out2, js2 = _shoot(tmp_path, "w2", "--mode", "both", "--workers", "2")
    assert (out2 / "shots.csv").read_text() == (out / "shots.csv").read_text()
    assert js2["modes"] == js["modes"]
    # resumable: the same command again finds every task stored and gives the same summary
    _, js3 = _shoot(tmp_path, "w1", "--mode", "both", "--workers", "1")
    assert js3["modes"] == js["modes"]


def test_bad_config_is_an_input_error(tmp_path):
    from vgrasp.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("shots = 0\n")
    assert main(["shoot", str(bad), "--out", str(tmp_path / "x")]) == 2
