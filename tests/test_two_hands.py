"""Two hands that touch: the hands' mutual collision (SimConfig.hands_collide, off by default) and
the tracking error kept a measure of tracking (frames where a hand touches anything are summarised apart)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import recording
from test_leap_playback import rec  # one cache of the parsed shared recordings
from vgrasp.leap.compare import frames_equal
from vgrasp.leap.frame import Frame
from vgrasp.leap.mirror import clap_frames, mirrored
from vgrasp.leap.recording import RecordingWriter
from vgrasp.replay import replay
from vgrasp.sim.world import SimConfig


def _clap_file(tmp_path, name="HandSplay-110fps.json.lz"):
    path = tmp_path / "clap.jsonl"
    with RecordingWriter(path) as w:
        for f in clap_frames(rec(name).frames):
            w.write(f)
    return path


def test_mirroring_twice_gives_the_hand_back():
    rng = np.random.default_rng(4)
    for f in rec("grab.json.lz").frames[::40]:
        m = rng.normal(size=3)
        m /= np.linalg.norm(m)
        c = rng.normal(scale=0.1, size=3)
        h = f.hands[0]
        once = mirrored(h, m, c, 99)
        back = mirrored(once, m, c, h.hand_id)
        assert once.side == "left" and back.side == "right"
        assert frames_equal(Frame(f.timestamp, f.frame_id, (back,)), Frame(f.timestamp, f.frame_id, (h,)), atol=1e-12)


def test_the_built_clap_meets():
    frames = clap_frames(rec("HandSplay-110fps.json.lz").frames)
    gap = [np.linalg.norm(f.hands[0].palm_position - f.hands[1].palm_position) * 1000 for f in frames]
    assert min(gap) == pytest.approx(16.0, abs=0.5) and max(gap) == pytest.approx(80.0, abs=0.5)


@pytest.mark.slow
def test_a_clap_tracks_with_the_default_no_hand_hand_collision(tmp_path):
    """Default: the hands pass through each other, so a clap tracks as each hand alone (the target:
    median <= 3 mm, p95 <= 8 mm; measured 0.17 / 1.18 mm) and no frame counts as a contact (no scene)."""
    r = replay(_clap_file(tmp_path)).report
    t = r["tracking_error_mm"]
    assert t["median"] <= 3.0 and t["p95"] <= 8.0, t
    assert r["tracking_error_in_contact_mm"] == {"median": 0.0, "p95": 0.0, "max": 0.0}
    assert [h["frames"] for h in r["hands"]] == [288, 288]


@pytest.mark.slow
def test_with_colliding_hands_the_blocked_frames_go_to_in_contact(tmp_path):
    """hands_collide = True: the palms push each other off their tracked poses while they touch (measured
    median 9.1, p95 37 mm); those frames count in tracking_error_in_contact_mm, and tracking_error_mm stays a
    measure of tracking (p95 1.4 mm)."""
    r = replay(_clap_file(tmp_path), sim_config=SimConfig(hands_collide=True)).report
    assert r["tracking_error_in_contact_mm"]["p95"] > 10.0, r["tracking_error_in_contact_mm"]
    t = r["tracking_error_mm"]
    assert t["median"] <= 3.0 and t["p95"] <= 8.0, t


@pytest.mark.slow
def test_the_command_line_flag_sets_the_same_choice(tmp_path, capsys):
    """``vgrasp replay --hands-collide`` is ``SimConfig(hands_collide=True)``; without it the hands pass through."""
    import json

    from vgrasp.cli import main

    path = _clap_file(tmp_path)
    assert main(["replay", str(path), "--json", "--hands-collide"]) == 0
    with_flag = json.loads(capsys.readouterr().out)
    assert with_flag["tracking_error_in_contact_mm"]["p95"] > 10.0, with_flag["tracking_error_in_contact_mm"]
    assert main(["replay", str(path), "--json"]) == 0
    without = json.loads(capsys.readouterr().out)
    assert without["tracking_error_in_contact_mm"] == {"median": 0.0, "p95": 0.0, "max": 0.0}


@pytest.mark.slow
def test_flapping_two_hands_meet_the_targets():
    t = replay(recording("flapping.json.lz")).report["tracking_error_mm"]
    assert t["median"] <= 3.0 and t["p95"] <= 8.0, t


# -- two-hand grasps in the engine --------------------------------------------------------------------------

from vgrasp.config import GraspConfig  # noqa: E402
from vgrasp.engine import BOTH, GraspEngine  # noqa: E402
from vgrasp.hand import default_hand  # noqa: E402
from vgrasp.leap.frame import HandFrame  # noqa: E402
from vgrasp.operators.scripted import min_jerk  # noqa: E402
from vgrasp.rules import ObjectProps  # noqa: E402
from vgrasp.tracking import HandTracker  # noqa: E402

#: The box: 30 cm wide (x) — more than any one hand spans —, 10 cm deep and high, 300 g, mu 0.8, on a table
#: whose top is at TABLE_Z (m).
BOX_HALF = (0.15, 0.05, 0.05)
BOX_MASS, BOX_MU, TABLE_Z = 0.3, 0.8, 0.20
PALM_HALF_THICKNESS = 0.012  # vgrasp.hand.calibrate.PALM_HALF_THICKNESS: palm centre to palm surface (m)
RATE_HZ = 110.0
#: The script (s): the palms come in from 30 mm off the box's ends to 5 mm into them, hold, lift 10 cm,
#: hold, and move 6 cm apart (both let go), then wait.
PHASES = (("in", 0.5), ("hold", 0.4), ("lift", 1.0), ("held", 0.3), ("out", 0.4), ("end", 0.8))
START_GAP, PRESS, LIFT, APART = 0.030, 0.005, 0.10, 0.060


def _flat_hand(side, x, z):
    """An open hand of the default model with its palm centre at (x, 0, z), facing the box, fingers along +y."""
    normal = np.array([-1.0 if side == "right" else 1.0, 0.0, 0.0])
    pose = dict(side=side, hand_id=1, palm_position=np.array([x, 0.0, z]), palm_normal=normal,
                palm_direction=np.array([0.0, 1.0, 0.0]), palm_velocity=np.zeros(3))
    placed = HandFrame(joints=np.zeros((5, 4, 3)), **pose)
    return HandFrame(joints=default_hand(side).fk_world(np.zeros((5, 4)), placed.palm_position, placed.palm2world), **pose)


def two_hand_frames(sides=("right", "left")):
    z0 = TABLE_Z + BOX_HALF[2]
    ends = np.cumsum([0.0] + [d for _, d in PHASES])
    frames = []
    for i in range(int(ends[-1] * RATE_HZ)):
        t = i / RATE_HZ
        k = int(np.searchsorted(ends, t, side="right")) - 1
        name, s = PHASES[k][0], min_jerk((t - ends[k]) / PHASES[k][1])
        gap = {"in": START_GAP + (-PRESS - START_GAP) * s, "out": -PRESS + (APART + PRESS) * s,
               "end": APART}.get(name, -PRESS)
        z = z0 + {"in": 0.0, "hold": 0.0, "lift": LIFT * s}.get(name, LIFT)
        x = BOX_HALF[0] + PALM_HALF_THICKNESS + gap
        hands = tuple(_flat_hand(side, x if side == "right" else -x, z) for side in sides)
        frames.append(Frame(timestamp=t, frame_id=i, hands=hands))
    return frames


def _run_two_hands(sim, sides=("right", "left"), **engine):
    sim.add_box((0.3, 0.3, TABLE_Z / 2), (0.0, 0.0, TABLE_Z / 2))
    box = sim.add_box(BOX_HALF, (0.0, 0.0, TABLE_Z + BOX_HALF[2] + 0.0005), mass=BOX_MASS, friction=BOX_MU)
    tracker = HandTracker(sim, lambda h: default_hand(h.side))
    eng = GraspEngine(tracker, GraspConfig(), **engine)
    eng.register_object(box, ObjectProps(mass=BOX_MASS, friction=BOX_MU))
    z = []
    for f in two_hand_frames(sides):
        tracker.step(f)
        eng.step(f)
        z.append(sim.client.getBasePositionAndOrientation(box)[0][2])
    return eng.events, np.array(z), box


def test_a_box_too_wide_for_one_hand_is_grasped_lifted_and_released_by_two(sim):
    """The target: a two-hand grasp of a 30 cm box attaches, lifts 10 cm and releases (scripted)."""
    events, z, box = _run_two_hands(sim)
    kinds = [(e.kind, e.side) for e in events]
    assert ("attach", BOTH) in kinds and ("release", BOTH) in kinds, kinds
    attach = next(e for e in events if e.kind == "attach")
    release = next(e for e in events if e.kind == "release")
    assert attach.object == release.object == box and attach.data["hands"] == ["right", "left"]
    ex = attach.explain
    assert ex["grasped"] and ex["fingers"] == ["thumb", "index"] and ex["anti_disturbance"]["pass"]
    assert attach.t < PHASES[0][1] + PHASES[1][1]  # before the lift
    assert (z.max() - z[0]) * 1000 > 0.95 * LIFT * 1000  # lifted with the hands (measured 101.6 mm)
    t_out = sum(d for _, d in PHASES[:4])
    assert release.t > t_out  # held until the hands moved apart ...
    assert z[-1] == pytest.approx(z[0], abs=0.005)  # ... then it fell back onto the table


def test_one_hand_alone_neither_attaches_nor_lifts_it(sim):
    events, z, _ = _run_two_hands(sim, ("right",))
    assert not any(e.kind == "attach" for e in events) and (z.max() - z[0]) < 0.01


def test_without_two_hand_judging_nothing_attaches(sim):
    """two_hands=False: no attach; the physics squeeze alone still carries the box part of the way (friction of
    the pressing palms, measured ~99 mm) — the engine's attach is what makes the hold independent of it."""
    events, _, _ = _run_two_hands(sim, two_hands=False)
    assert not any(e.kind == "attach" for e in events)


def test_the_two_hand_step_reuses_the_frames_read_of_the_contacts(sim):
    """PyBullet is asked for each hand's contact points at most once a frame: the two-hand step's touched
    objects, pooled contacts and per-hand grips come from the same read (attach and release frames included)."""
    sim.add_box((0.3, 0.3, TABLE_Z / 2), (0.0, 0.0, TABLE_Z / 2))
    box = sim.add_box(BOX_HALF, (0.0, 0.0, TABLE_Z + BOX_HALF[2] + 0.0005), mass=BOX_MASS, friction=BOX_MU)
    tracker = HandTracker(sim, lambda h: default_hand(h.side))
    eng = GraspEngine(tracker, GraspConfig())
    eng.register_object(box, ObjectProps(mass=BOX_MASS, friction=BOX_MU))
    asked: list = []
    read = eng._contact_points

    def counted(**kw):
        asked.append(kw["bodyA"])
        return read(**kw)

    eng._contact_points = counted
    most = 0
    for f in two_hand_frames():
        tracker.step(f)
        asked.clear()
        eng.step(f)
        most = max([most] + [asked.count(b) for b in set(asked)])
        assert eng.contact_points("left") is eng.contact_points("left")  # asked again: the same read
    kinds = [e.kind for e in eng.events]
    assert "attach" in kinds and "release" in kinds and most == 1
