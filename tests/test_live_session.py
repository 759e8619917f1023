"""``vgrasp live`` against a local stand-in Leap service streaming a shared recording at the device's 110 Hz:
warm-up, the engine's events, no frame lost, reconnects, waiting, and record -> replay gives the same events."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import recording
from vgrasp.leap.live import ReplayServer
from vgrasp.leap.playback import read_recording
from vgrasp.replay import replay
from vgrasp.session import run_live

#: The Leap's own frame rate (frames/s), as the stand-in service streams.
LEAP_FPS = 110.0
RECONNECT_LOSS_FRAMES = int(0.5 * LEAP_FPS)  # frames lost while a reconnect takes up to 0.5 s
REPO = Path(__file__).resolve().parents[1]
#: The contract's keys of ``vgrasp live --json``.
LIVE_KEYS = {"frames", "seconds", "reconnects", "record", "latency_ms", "calibration", "events"}


def _until_idle():
    """A (should_stop, on_notice) pair that ends the session once the service has gone quiet."""
    state = {"idle": False}

    def on_notice(kind, info):
        if kind == "waiting":
            state["idle"] = True

    return (lambda: state["idle"]), on_notice


def _session(path, tmp_path, **server):
    stop, notice = _until_idle()
    rec = tmp_path / "live.jsonl"
    with ReplayServer(path, fps=LEAP_FPS, **server) as srv:
        r = run_live(srv.url, scene="grab_demo", record=rec, calibration_frames=110, should_stop=stop,
                     on_notice=notice, connect_timeout_s=10)
        sent = srv.frames_sent
    return r, rec, sent


def _accounted(r) -> int:
    return r["frames"] + r["warmup_frames"] + r["filtered"] + sum(r["dropped"].values())


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """A session over the whole of grab.json.lz, no drop."""
    return _session(recording("grab.json.lz"), tmp_path_factory.mktemp("plain"))


@pytest.mark.slow
def test_live_session_grasps_loses_no_frame_and_its_record_replays_to_the_same_events(plain):
    n = read_recording(recording("grab.json.lz")).read
    r, rec, sent = plain
    assert LIVE_KEYS <= r.keys() and set(r["latency_ms"]) == {"p50", "p99", "max"}
    assert sent == n and r["read"] == n and _accounted(r) == n  # every frame sent was judged or counted
    assert r["calibration"]["model"] == "calibrated" and r["warmup_frames"] == 110
    assert r["reconnects"] == 0
    kinds = [e["event"] for e in r["events"]]
    assert "attach" in kinds and "release" in kinds
    assert r["events_total"] == len(r["events"]) and r["events_dropped"] == 0
    lat = r["latency_ms"]
    assert 0 < lat["p50"] <= lat["p99"] <= lat["max"]
    # per frame the thread's CPU time is at most the wall time, so every quantile too (the kernel's CPU-time
    # accounting can run a few tens of µs ahead of the wall clock: measured up to 42 µs)
    cpu = r["cpu_ms"]
    assert all(0 < cpu[k] <= lat[k] + 0.05 for k in ("p50", "p99", "max")), (cpu, lat)
    again = replay(rec, scene="grab_demo").report
    assert again["frames"]["valid"] == r["frames"] + r["filtered"]
    assert again["events"] == r["events"]
    assert again["objects"] == r["objects"]


@pytest.mark.slow
def test_a_live_session_keeps_its_latest_events_and_counts_the_rest(plain, tmp_path, monkeypatch):
    """A session has no end: the report keeps the latest LIVE_EVENTS_KEPT events (here 5) and counts all;
    the kept ones are the unbounded session's last ones."""
    import vgrasp.session

    monkeypatch.setattr(vgrasp.session, "LIVE_EVENTS_KEPT", 5)
    r, _, _ = _session(recording("grab.json.lz"), tmp_path)
    every = plain[0]["events"]
    assert len(every) > 5
    assert r["events"] == every[-5:]
    assert r["events_total"] == len(every) and r["events_dropped"] == len(every) - 5


@pytest.mark.slow
def test_a_service_drop_is_reconnected_and_the_events_continue(plain, tmp_path):
    path = recording("grab.json.lz")
    frames = read_recording(path).frames
    n = len(frames)
    r, rec, _ = _session(path, tmp_path, drop_after=200)
    assert r["reconnects"] == 1
    assert r["read"] == n and _accounted(r) == n
    t_drop = frames[199].timestamp
    assert any(e["t"] > t_drop for e in r["events"]), r["events"]
    # the reconnect lost no frame: the same frames, the same events as the session without a drop
    assert r["events"] == plain[0]["events"] and r["objects"] == plain[0]["objects"]
    assert replay(rec, scene="grab_demo").report["events"] == r["events"]


@pytest.mark.slow
def test_an_oversized_message_is_refused_counted_and_the_session_goes_on(tmp_path):
    """A 4 MiB message from the service (over the 1 MiB default cap) is refused unread, counted as
    ``dropped["oversized"]``, the service reconnected, and the session judges the rest of the file."""
    path = recording("grab.json.lz")
    frames = read_recording(path).frames
    r, rec, sent = _session(path, tmp_path, inject={200: ("x" * (64 << 10), 64)})
    assert r["dropped"] == {"oversized": 1} and r["reconnects"] == 1
    # frames the server sent into the closed connection before it saw the close are lost: one or two
    # at 110 Hz on an idle machine; the bound allows half a second of a loaded CI machine's reconnect
    assert _accounted(r) == r["read"] and r["read"] >= len(frames) - RECONNECT_LOSS_FRAMES, r["read"]
    assert any(e["t"] > frames[199].timestamp for e in r["events"]), r["events"]


def _cli(*args, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, "-m", "vgrasp", "live", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=REPO)


@pytest.mark.slow
def test_live_cli_json_contract_and_waiting_for_a_stalled_service(tmp_path):
    path = recording("grab.json.lz")  # 374 frames, ~3.4 s; then the service stays connected and silent
    rec = tmp_path / "s.jsonl"
    with ReplayServer(path, fps=LEAP_FPS) as srv:
        p = _cli("--url", srv.url, "--scene", "grab_demo", "--seconds", "12", "--record", str(rec), "--json")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert p.stdout.count("\n") == 1 and LIVE_KEYS <= doc.keys()
    assert doc["record"] == str(rec) and rec.is_file()
    assert isinstance(doc["frames"], int) and isinstance(doc["seconds"], float)
    assert "waiting for hands" in p.stderr  # the service went silent: waited for, not a crash
    assert "attach" in p.stderr  # events printed as they happen
    assert replay(rec, scene="grab_demo").report["events"] == doc["events"]


@pytest.mark.slow
def test_no_service_is_one_line_and_exit_2():
    p = _cli("--url", "ws://127.0.0.1:9/v6.json", "--connect-timeout", "0.5", "--seconds", "1")
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "no Leap service answered" in p.stderr, p.stderr


@pytest.mark.parametrize("args,words", [
    (["--seconds", "0"], "--seconds"),
    (["--calibration-frames", "3"], "--calibration-frames"),
    (["--scene", "kitchen"], "kitchen"),
    (["--url", "http://x"], "URL"),
])
@pytest.mark.slow
def test_bad_options_are_one_line(args, words):
    p = _cli(*args, "--connect-timeout", "0.5")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and words in p.stderr, p.stderr
