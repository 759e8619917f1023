"""Shooting task: the engine-validated grasp, perfect aim, determinism, the CLI and its outputs."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


@pytest.mark.slow
def test_handle_trial_deterministic():
    cfg = ShootingConfig(subjects=1, shots=2, seed=3, max_operation_s=20.0)
    a = run_trial(cfg, 0, "handle")["shots"]
    b = run_trial(cfg, 0, "handle")["shots"]
    assert a == b


@pytest.mark.slow
def test_gesture_grasp_attaches_through_the_engine_and_carries_to_the_flange():
    """The operator reaches, comes down on the upside-down gun and closes: the engine attaches it with
    Rules 1, 2 and anti-disturbance passing; the measured palm→gun transform is then the arm's
    flange→gun (in physics, after mounting), close to the designed grasp; the operation ends in a shot."""
    from vgrasp.arm.dh import rotation_error

    cfg = ShootingConfig(subjects=1, shots=1, seed=2, max_operation_s=20.0)
    trace, log = [], []
    rec = run_trial(cfg, 0, "gesture", trace=trace,
                    on_tick=lambda tk: log.append((tk.event, tk.held, tk.arm.sim.steps, tk.hand is not None)))["shots"][0]
    # the operation's state machine: GRASP (hand world open, the arm world waits) -> attach -> AIM (the arm
    # world steps, the hand world let go) -> shot
    events = [e for e, *_ in log]
    a = events.index("attach")
    assert events.count("attach") == 1 and events[-1] == "shot" and set(events[:a]) == {"tick"}
    assert all(not held and hand for _, held, _, hand in log[:a + 1])
    assert len({steps for _, _, steps, _ in log[:a + 1]}) == 1  # no arm step before the grasp
    assert all(held and not hand for _, held, _, hand in log[a + 1:])
    assert log[-2][2] > log[a + 1][2]  # the arm world steps while aiming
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


@pytest.mark.slow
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


@pytest.mark.slow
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
    for f in ("shots.csv", "fig_time.png", "results.sqlite"):  # and keeps the run it resumed
        assert (out / f).is_file(), f


@pytest.mark.slow
def test_shoot_tables_are_whole_or_untouched_and_a_live_run_does_not_replace_a_run(tmp_path, monkeypatch, capsys):
    """Tables and figures are staged and moved in when the command finishes: a Ctrl-C while they are
    written leaves the previous ones byte for byte. A live session (which cannot resume) into a folder
    holding a run is refused without --fresh, before it connects."""
    import vgrasp.tasks.shooting.report as report
    from vgrasp.cli import main

    out, _ = _shoot(tmp_path, "r")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and not p.name.startswith("results.sqlite")}
    assert {"shots.csv", "fig_time.png"} <= set(before)
    real = report.write_outputs

    def cut(folder, results, summary):
        real(folder, results, summary)
        (folder / "shots.csv").write_text("subject,mo")  # half-written
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "write_outputs", cut)
    args = ["shoot", "--subjects", "2", "--shots", "1", "--seed", "5", "--out", str(out), "--json"]
    assert main(args) == 130
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and not p.name.startswith("results.sqlite")}
    assert after == before
    capsys.readouterr()
    assert main(["shoot", "--live", "ws://127.0.0.1:9/v6.json", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a run" in err and "--fresh" in err and err.count("\n") == 1, err
    assert (out / "results.sqlite").is_file() and (out / "shots.csv").read_bytes() == before["shots.csv"]


def test_bad_config_is_an_input_error(tmp_path):
    from vgrasp.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("shots = 0\n")
    assert main(["shoot", str(bad), "--out", str(tmp_path / "x")]) == 2


def test_bad_engine_key_is_one_line_before_any_work(tmp_path, capsys):
    """A typo'd key in the [engine] table is refused when the config loads (it used to load, then kill
    the first gesture operation with a traceback): exit 2, one stderr line naming the file and the key,
    no output folder."""
    from vgrasp.cli import main

    bad = tmp_path / "engine.toml"
    bad.write_text("[engine]\nanglez = 95\n")
    assert main(["shoot", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "engine.toml" in err[0] and "anglez" in err[0] and "[engine]" in err[0]
    assert not (tmp_path / "x").exists()
    bad.write_text("[engine]\nangle_deg = 200\n")  # a known key, out of range
    assert main(["shoot", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "engine.toml" in err[0] and "angle_deg" in err[0]


def _gesture_setup(cfg, subject=0):
    from vgrasp.hand import default_hand
    from vgrasp.operators.human import GestureOperator
    from vgrasp.tasks.shooting import start_offsets, trial_rng

    model = default_hand(cfg.hand_side)
    params = cfg.population.sample(np.random.default_rng(subject + 100))
    op = GestureOperator(params, model, trial_rng(cfg, subject, "gesture"), rate_hz=cfg.rate_hz,
                         noise=cfg.tracking_noise)
    return model, op, start_offsets(cfg, subject)


@pytest.mark.slow
def test_reused_hand_world_gives_the_same_operation_as_a_fresh_one():
    """One hand world per trial: after an operation grasped (and moved) its gun, reset() restores the
    settled world, so the next operation's record equals the same operation in a fresh world."""
    from vgrasp.tasks.shooting import HandScene, gesture_operation

    cfg = ShootingConfig(subjects=1, shots=1, seed=6, max_operation_s=20.0)
    model, op, off = _gesture_setup(cfg)
    arm = ArmScene(cfg)
    try:
        fresh = gesture_operation(cfg, arm, op, model, off[0])
    finally:
        arm.close()
    world = HandScene(cfg, model)
    arms = [ArmScene(cfg), ArmScene(cfg)]
    try:
        pose0 = world.gun.pose()
        m2, other, off2 = _gesture_setup(cfg, subject=3)  # another operator dirties the world first
        gesture_operation(cfg, arms[0], other, m2, off2[0], hand_world=world)
        assert world.engine.held(world.side) == world.gun.body_id  # it held (and moved) the gun
        m3, same, _ = _gesture_setup(cfg)
        reused = gesture_operation(cfg, arms[1], same, m3, off[0], hand_world=world)
        world.reset()
        c = world.sim.client
        assert c.getNumConstraints() == 0 and not world.tracker.bodies
        assert all(np.array_equal(a, b) for a, b in zip(world.gun.pose(), pose0))
    finally:
        world.close()
        for a in arms:
            a.close()
    assert reused == fresh


@pytest.mark.slow
def test_hand_world_steps_physics_only_near_the_gun():
    """Far from the gun the hand body follows the frames without physics steps; physics starts in the first
    frame within NEAR_GUN_M of the gun or cradle — before any contact — and stays on."""
    from vgrasp.leap.frame import Frame
    from vgrasp.operators.human import GestureScene
    from vgrasp.tasks.shooting import HandScene, grasp_palm_pose
    from vgrasp.tasks.shooting.grasp import APPROACH_M, HAND_REST_POSITION, HAND_REST_ROTATION
    from vgrasp.tasks.shooting.hand_scene import NEAR_GUN_M

    cfg = ShootingConfig(subjects=1, shots=1, seed=6)
    model, op, _ = _gesture_setup(cfg)
    gp, gR = grasp_palm_pose()
    op.begin(GestureScene(HAND_REST_POSITION, HAND_REST_ROTATION, gp, gR, np.zeros((3, 2)), 0.0,
                          approach=np.array([0.0, 0.0, APPROACH_M])), 0.0)
    world = HandScene(cfg, model)
    try:
        c = world.sim.client
        steps0 = world.sim.steps
        switched, held, ever_held = None, False, False
        for k in range(int(3.0 * cfg.rate_hz)):
            t = k / cfg.rate_hz
            hf = op.tick(t, None, held)
            was = world.physics
            held = world.step(Frame(timestamp=t, frame_id=k, hands=(hf,)))
            ever_held = ever_held or held
            body = world.tracker.bodies[world.side]
            if not world.physics:
                assert world.sim.steps == steps0  # far: teleported, not stepped
                p, _ = body.palm_pose()
                assert np.allclose(p, hf.palm_position)
            elif not was:
                switched = k
                assert world.physics_from_s == t
                near = [d[8] for o in world._near_bodies for d in c.getClosestPoints(body.body, o, NEAR_GUN_M)]
                assert near and min(near) > 0.0  # within the margin, not touching yet
            if switched is not None and k > switched:
                assert world.physics and world.sim.steps > steps0
        assert switched is not None and switched > 10  # the hand started far (react, reach) ...
        assert ever_held  # ... and still grasped the gun
    finally:
        world.close()


def test_mount_starts_the_gun_at_rest():
    cfg = ShootingConfig(subjects=1, shots=1)
    arm = ArmScene(cfg)
    try:
        arm.sim.step(240)  # the spare gun falls (it waits 5 m below the arm)
        assert abs(arm.sim.client.getBaseVelocity(arm.gun.body_id)[0][2]) > 5.0
        arm.mount(nominal_palm2obj(arm.tool), (0.05, -0.03))
        v, w = arm.sim.client.getBaseVelocity(arm.gun.body_id)
        assert np.allclose(v, 0.0) and np.allclose(w, 0.0)
    finally:
        arm.close()


def test_fast_muzzle_ray_matches_the_object_pose():
    from vgrasp.arm.pose import pose_matrix

    cfg = ShootingConfig(subjects=1, shots=1)
    arm = ArmScene(cfg)
    try:
        arm.mount(nominal_palm2obj(arm.tool), (0.07, 0.02))
        arm.sim.step(30)
        G = pose_matrix(*arm.gun.pose())
        p, d = arm.muzzle_ray()
        assert np.allclose(p, G[:3, :3] @ arm.muzzle_obj + G[:3, 3], atol=1e-7)
        assert np.allclose(d, G[:3, :3] @ arm.barrel_obj, atol=1e-6)
        assert np.allclose(arm.aim_error(), (0.07, 0.02), atol=5e-4)
    finally:
        arm.close()


# the operator's per-frame fast paths (vgrasp/operators/motor.py) against their reference implementations


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-4.0, 4.0), min_size=3, max_size=3), st.sampled_from([1e-13, 1e-6, 1e-3, 1.0]))
def test_rotvec_matrix_equals_scipy(v, scale):
    from scipy.spatial.transform import Rotation

    from vgrasp.operators.motor import rotvec_matrix

    r = np.asarray(v) * scale
    assert np.allclose(rotvec_matrix(r), Rotation.from_rotvec(r).as_matrix(), atol=1e-12)


@pytest.mark.slow
@given(st.floats(-2.0, 3.0))
def test_min_jerk_scalar_equals_min_jerk(s):
    from vgrasp.operators.motor import min_jerk, min_jerk_scalar

    assert min_jerk_scalar(s) == pytest.approx(float(min_jerk(s)), abs=1e-15)


@pytest.mark.dask
def test_dask_scheduler_gives_the_same_shots_as_the_local_pool(tmp_path):
    """`vgrasp shoot --scheduler tcp://…` on a real scheduler and worker on 127.0.0.1 gives the same
    shots as a local process-pool run (per-task seeds come from (seed, subject, mode), not from order)."""
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, timeout=60)
    try:
        out_d, js_d = _shoot(tmp_path, "dask", "--mode", "handle", "--scheduler", cluster.scheduler_address)
    finally:
        cluster.close(timeout=60)
    out_l, js_l = _shoot(tmp_path, "local", "--mode", "handle", "--workers", "2")
    assert (out_d / "shots.csv").read_text() == (out_l / "shots.csv").read_text()
    assert js_d["modes"] == js_l["modes"]
