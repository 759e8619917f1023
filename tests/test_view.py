"""The browser view in a real browser: Debian's chromium driven by Playwright (no browser download).

A paced replay of the shared grab recording with the grab_demo scene streams to the page; the page shows the
scene (the ball's red and the hand's skin colour where the page projects them), receives poses at the
stream's rate, pauses the session; the export plays from file:// with every network request refused.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import recording
from vgrasp.replay import replay
from vgrasp.view.export import write_export
from vgrasp.view import feed as feed_module
from vgrasp.view.feed import HEADER_FLOATS, ViewFeed
from vgrasp.view.server import ViewServer

CHROMIUM = "/usr/bin/chromium"
#: Software WebGL in a headless browser without a GPU (SwiftShader through ANGLE).
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
VIEWPORT = {"width": 960, "height": 640}
#: The issue's target: at least this many pose messages per second from a 60 Hz or faster stream.
MIN_MESSAGES_PER_S = 50


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _pixels(page) -> np.ndarray:
    """The page's screenshot as an RGB array (CSS pixels: device scale 1)."""
    img = cv2.imdecode(np.frombuffer(page.screenshot(), np.uint8), cv2.IMREAD_COLOR)
    return img[:, :, ::-1].astype(int)


#: Half-size (px) of the window around a node's projected centre searched for its colour (the hand may hide
#: the middle of the ball), and how many pixels of the colour that window must hold.
WINDOW_PX, MIN_PIXELS = 20, 40


def _count(rgb: np.ndarray, xy, test) -> int:
    x, y = int(round(xy[0])), int(round(xy[1]))
    w = rgb[max(0, y - WINDOW_PX):y + WINDOW_PX + 1, max(0, x - WINDOW_PX):x + WINDOW_PX + 1].reshape(-1, 3)
    return int(sum(test(c) for c in w))


def _is_red(c) -> bool:  # the rubber ball (0.85, 0.25, 0.2), lit
    return c[0] > 100 and c[0] > 1.6 * c[1] and c[0] > 1.6 * c[2]


def _is_skin(c) -> bool:  # the hand (0.85, 0.68, 0.55), lit
    return c[0] > 120 and c[0] > c[1] > c[2] and c[0] - c[2] > 25 and c[0] < 1.6 * c[2]


def _is_background(c) -> bool:  # the page's background (0x20242c) or the ground (0x50545c), lit
    return c[2] >= c[0] and c[2] - c[0] <= 30


def _check_colours(page) -> None:
    """The ball's red and the hand's skin around the screen points the page projects them to; the
    background, and no red, in the bottom-right corner."""
    rgb = _pixels(page)
    ball, hand = page.evaluate("[window.vgrasp.project('object', 'ball'), window.vgrasp.project('hand')]")
    assert _count(rgb, ball, _is_red) >= MIN_PIXELS
    assert _count(rgb, hand, _is_skin) >= MIN_PIXELS
    assert _count(rgb, ball, _is_skin) < (2 * WINDOW_PX + 1) ** 2  # not all hand there either
    assert _count(rgb, (VIEWPORT["width"] - 30, VIEWPORT["height"] - 30), _is_background) >= MIN_PIXELS
    assert _count(rgb, (VIEWPORT["width"] - 30, VIEWPORT["height"] - 30), _is_red) == 0


#: What a page opened from a file may load: itself and the module URLs it makes.
LOCAL = ("file:", "blob:", "data:")


def _offline(browser):
    """A browser context whose every request other than file/blob/data is aborted, and the list of the
    requests it saw."""
    ctx = browser.new_context(viewport=VIEWPORT)
    requests: list = []
    ctx.on("request", lambda r: requests.append(r.url))
    ctx.route("**/*", lambda route: route.continue_() if route.request.url.startswith(LOCAL) else route.abort())
    return ctx, requests


def _until(cond, timeout_s: float = 10.0) -> None:
    import time

    t = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < t, "timed out"
        time.sleep(0.02)


def _wait_scene(page):
    page.wait_for_function("window.vgrasp && window.vgrasp.sceneLoaded && window.vgrasp.header !== null", timeout=30000)


def test_the_page_shows_the_scene_streams_poses_and_pauses(browser):
    feed = ViewFeed(pace=True)
    feed.command('{"cmd": "pause"}')  # the session waits at its first frame until the page is there
    with ViewServer(feed) as server:
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", server.url)
        done = {}
        run = threading.Thread(target=lambda: done.setdefault(
            "report", replay(recording("grab.json.lz"), hand="right", scene="grab_demo", view=feed).report))
        run.start()
        page = browser.new_page(viewport=VIEWPORT)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        outside = []
        page.on("request", lambda r: None if r.url.startswith(server.url.rstrip("/")) or r.url.startswith("ws")
                else outside.append(r.url))
        page.goto(server.url)
        _wait_scene(page)
        nodes = page.evaluate("window.vgrasp.nodes()")
        assert {n["role"] for n in nodes} >= {"ground", "table", "object", "hand"}
        page.wait_for_timeout(300)
        _check_colours(page)
        assert "right" in page.inner_text("#sides")
        # streaming: the session runs at the recording's pace (~110 Hz)
        feed.command('{"cmd": "resume"}')
        page.wait_for_timeout(300)
        m0, t0 = page.evaluate("[window.vgrasp.messages, performance.now()]")
        page.wait_for_timeout(1000)
        m1, t1 = page.evaluate("[window.vgrasp.messages, performance.now()]")
        rate = (m1 - m0) / ((t1 - t0) / 1000)
        assert rate >= MIN_MESSAGES_PER_S, rate
        # pause from the page: the session stops stepping
        page.click("#pause")
        page.wait_for_function("window.vgrasp.header[6] === 1", timeout=5000)
        n = feed.frame_no
        page.wait_for_timeout(400)
        assert feed.frame_no == n and feed.paused
        page.click("#step")
        _until(lambda: feed.frame_no == n + 1)
        page.wait_for_timeout(400)
        assert feed.frame_no == n + 1  # one frame, then paused again
        page.click("#pause")  # resume
        run.join(timeout=60)
        assert not run.is_alive()
        page.wait_for_function("document.querySelectorAll('#log .attach').length === 2", timeout=10000)  # the demo's two holds reached the log
        assert not errors and not outside, (errors, outside)
        page.close()
    assert len([e for e in done["report"]["events"] if e["event"] == "attach"]) == 2


def test_page_messages_are_only_pause_resume_step():
    feed = ViewFeed()
    for junk in ("", "x", '{"cmd": "__import__(\\"os\\")"}', '{"cmd": ["pause"]}', "[1,2]", '{"cmd": "pause"' + " " * 300 + "}",
                 b"\x00\x01"):
        assert not feed.command(junk)
    assert feed.refused == 7 and not feed.paused
    assert feed.command('{"cmd": "pause"}') and feed.paused


@pytest.mark.parametrize("path,status", [("/", 403), ("/?token=wrong", 403), ("/ws", 403), ("/static/app.js", 200),
                                         ("/static/../server.py", 404), ("/static/three/LICENSE", 404)])
def test_off_loopback_the_page_needs_the_printed_token(path, status):
    with ViewServer(ViewFeed(), host="0.0.0.0") as server:
        assert server.token and f"?token={server.token}" in server.url
        base = f"http://127.0.0.1:{server.port}"
        try:
            got = urllib.request.urlopen(base + path, timeout=5).status
        except urllib.error.HTTPError as exc:
            got = exc.code
        assert got == status
        assert urllib.request.urlopen(f"{base}/?token={server.token}", timeout=5).status == 200


def test_the_export_plays_offline_with_the_network_blocked(browser, tmp_path):
    feed = ViewFeed(keep=True)
    replay(recording("grab.json.lz"), hand="right", scene="grab_demo", view=feed)
    out = write_export(feed.kept, tmp_path / "grab.html")
    size = out.stat().st_size
    assert size <= 5_000_000, size  # the bound for a 3 s replay
    ctx, requests = _offline(browser)
    page = ctx.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(out.as_uri())
    _wait_scene(page)
    page.click("#pause")
    page.evaluate("(() => { const t = document.getElementById('timeline'); t.value = '0'; t.dispatchEvent(new Event('input')); })()")
    page.wait_for_timeout(300)
    _check_colours(page)
    assert page.evaluate("Number(document.getElementById('timeline').max)") == len(feed.kept.frames) - 1
    assert all(u.startswith(LOCAL) for u in requests), requests
    assert not errors, errors
    ctx.close()


def test_frames_are_float32_with_the_documented_header():
    feed = ViewFeed(keep=True)
    replay(recording("pinch.json.lz"), hand="right", scene="pinch_demo", view=feed)
    f = np.frombuffer(feed.kept.frames[-1], "<f4")
    version, t, frame, n_nodes, n_ghost, n_contacts = f[:6]
    assert version == 1 and frame == len(feed.kept.frames) - 1 and t > 0
    assert f.size == HEADER_FLOATS + 7 * n_nodes + 3 * n_ghost + 6 * n_contacts
    roles = [n["role"] for n in feed.scene["nodes"]]
    assert n_nodes == len(roles) and n_ghost == 2 * 21
    # ground, table, shaker; the hand's palm and 3 bones of each finger (the metacarpal links have no shape)
    assert [roles.count(r) for r in ("ground", "table", "object", "hand")] == [1, 1, 1, 1 + 5 * 3]
    assert any(np.frombuffer(b, "<f4")[5] > 0 for b in feed.kept.frames)  # the pads touched the shaker


@pytest.mark.parametrize("name,scene", [("pinch.json.lz", "pinch_demo"), ("grab.json.lz", "grab_demo")])
def test_frames_carry_what_pybullet_reads_now_and_the_state_the_engine_holds(name, scene):
    """The feed's shortcuts (poses of the ground and table read once, the objects' poses the session read,
    one getLinkStates per hand, the state message made when read) send what direct reads give."""
    feed = ViewFeed()
    publish, checked = feed.publish, {"frames": 0, "contacts": 0, "reasons": 0}

    def check(session, frame, events):
        publish(session, frame, events)
        c = session.sim.client
        f = np.frombuffer(feed.latest, "<f4")
        n_nodes, n_ghost, n_contacts = (int(x) for x in f[3:6])
        poses = f[HEADER_FLOATS:HEADER_FLOATS + 7 * n_nodes].reshape(-1, 7)
        for row, node in zip(poses, feed.scene["nodes"]):
            b, link = node["body"], node["link"]
            p, q = c.getBasePositionAndOrientation(b) if link < 0 else c.getLinkState(b, link)[:2]
            np.testing.assert_allclose(row, [*p, *q], atol=1e-6)
        want = [x for h in session.tracker.bodies.values() for pt in c.getContactPoints(bodyA=h.body)
                for x in (*pt[6], *pt[7])][: 6 * n_contacts]
        np.testing.assert_allclose(f[f.size - 6 * n_contacts:], want, atol=1e-6)
        for side, doc in feed.state["sides"].items():
            ex = session.engine.last_explain.get(side)
            assert doc["reasons"] == ([] if ex is None else list(ex.reasons))
            checked["reasons"] += bool(doc["reasons"])
        checked["frames"] += 1
        checked["contacts"] += n_contacts > 0

    feed.publish = check
    replay(recording(name), hand="right", scene=scene, view=feed)
    assert checked["frames"] == feed.frame_no > 100 and checked["contacts"] > 10 and checked["reasons"] > 10


def _ws_messages(port: int, until, timeout_s: float = 10.0) -> list:
    """Messages a WebSocket client of the view server on ``port`` receives until ``until(messages)`` holds."""
    from websockets.sync.client import connect

    got: list = []
    with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=timeout_s) as ws:
        while not until(got):
            msg = ws.recv(timeout=timeout_s)
            got.append(json.loads(msg) if isinstance(msg, str) else msg)
    return got


@pytest.mark.parametrize("kept", [1, 3])
def test_the_feed_keeps_only_the_latest_events_for_a_page(monkeypatch, kept):
    """A live session runs for hours: the feed keeps its last VIEW_EVENTS events (numbered by seq), a page
    that connects late is sent those."""
    monkeypatch.setattr(feed_module, "VIEW_EVENTS", kept)
    feed = ViewFeed()
    events = replay(recording("grab.json.lz"), hand="right", scene="grab_demo", view=feed).report["events"]
    n = len(events)
    assert n > kept
    assert feed.events_total == n and len(feed.events) == kept
    assert [d["seq"] for d in feed.events] == list(range(n - kept, n))
    assert [d["event"] for d in feed.events] == [e["event"] for e in events[-kept:]]
    assert feed.events_since(0) == (list(feed.events), n)  # the older ones are gone
    assert feed.events_since(n - 1) == ([feed.events[-1]], n) and feed.events_since(n) == ([], n)
    assert feed.scene["max_events"] == kept
    with ViewServer(feed) as server:
        got = _ws_messages(server.port, lambda m: any(isinstance(x, bytes) for x in m))
    sent = [e for m in got if isinstance(m, dict) and m["type"] == "events" for e in m["events"]]
    assert [e["seq"] for e in sent] == list(range(n - kept, n))


def test_a_late_page_shows_the_latest_events_only_and_an_idle_page_draws_nothing(browser, monkeypatch):
    monkeypatch.setattr(feed_module, "VIEW_EVENTS", 3)
    feed = ViewFeed()
    events = replay(recording("grab.json.lz"), hand="right", scene="grab_demo", view=feed).report["events"]
    with ViewServer(feed) as server:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(server.url)
        _wait_scene(page)
        page.wait_for_function("document.querySelectorAll('#log .event').length === 3", timeout=10000)
        shown = page.evaluate("[...document.querySelectorAll('#log .event')].map((e) => e.className)")
        # the run has ended: nothing changes, so the canvas is not redrawn; an orbit drag redraws it
        page.wait_for_timeout(300)
        r0 = page.evaluate("window.vgrasp.rendered")
        page.wait_for_timeout(500)
        idle = page.evaluate("window.vgrasp.rendered") - r0
        page.mouse.move(480, 320)
        page.mouse.down()
        page.mouse.move(540, 340, steps=5)
        page.mouse.up()
        page.wait_for_timeout(200)
        orbit = page.evaluate("window.vgrasp.rendered") - r0 - idle
        page.close()
    assert shown == [f"event {e['event']}" for e in events[-3:]]
    assert idle == 0 and orbit > 0, (idle, orbit)


@pytest.mark.slow  # a subprocess or a served session of several seconds
def test_cli_prints_the_view_url_first_on_stderr(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "vgrasp", "replay", str(recording("pinch.json.lz")), "--scene",
                           "pinch_demo", "--view", "--json", "--export-html", str(tmp_path / "p.html")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    first = proc.stderr.splitlines()[0]
    assert re.fullmatch(r"view: http://127\.0\.0\.1:\d+/", first), first
    assert LINGERING not in proc.stderr  # not a terminal: the view ends with the run
    doc = json.loads(proc.stdout)
    assert doc["view"]["frames"] == doc["frames"]["valid"] and doc["export_html"] == str(tmp_path / "p.html")
    assert (tmp_path / "p.html").stat().st_size > 1_000_000


LINGERING = "view: the run has ended; still serving its last frame"


def _replay_cmd(*extra) -> list:
    return [sys.executable, "-m", "vgrasp", "replay", str(recording("pinch.json.lz")), "--scene", "pinch_demo",
            "--view", "--json", *extra]


@pytest.mark.parametrize("flag,interactive,stopped,want", [
    (None, False, False, 0.0), (None, True, False, float("inf")), (None, True, True, 0.0),
    (2.5, False, False, 2.5), (2.5, True, True, 2.5), (0.0, True, False, 0.0)])
def test_the_view_lingers_on_a_terminal_or_when_asked(flag, interactive, stopped, want):
    from argparse import Namespace

    from vgrasp.cli._view import linger_seconds

    assert linger_seconds(Namespace(linger=flag), stopped_by_user=stopped, interactive=interactive) == want


def _last_frame_no(port: int) -> int:
    got = _ws_messages(port, lambda m: any(isinstance(x, bytes) for x in m))
    return int(np.frombuffer(next(x for x in got if isinstance(x, bytes)), "<f4")[2])


@pytest.mark.slow  # a subprocess or a served session of several seconds
def test_replay_linger_keeps_serving_the_end_state_then_exits():
    import time

    proc = subprocess.Popen(_replay_cmd("--linger", "5"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = int(re.fullmatch(r"view: http://127\.0\.0\.1:(\d+)/", proc.stderr.readline().strip()).group(1))
        line = proc.stderr.readline()
        assert line.startswith(LINGERING) and "for 5 s" in line, line
        t = time.monotonic()
        assert urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5).status == 200
        last = _last_frame_no(port)
        out, err = proc.communicate(timeout=60)
        assert time.monotonic() - t >= 3.0
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    doc = json.loads(out)
    assert last == doc["view"]["frames"] - 1  # the end state


@pytest.mark.slow  # a subprocess or a served session of several seconds
def test_on_a_terminal_replay_view_serves_until_ctrl_c():
    import os
    import pty
    import select
    import signal

    master, slave = pty.openpty()
    proc = subprocess.Popen(_replay_cmd(), stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    seen = b""
    try:
        while LINGERING.encode() not in seen:
            ready, _, _ = select.select([master], [], [], 60)
            assert ready and proc.poll() is None, seen[-2000:]
            seen += os.read(master, 65536)
        port = int(re.search(rb"view: http://127\.0\.0\.1:(\d+)/", seen).group(1))
        assert b"until Ctrl-C" in seen
        select.select([], [], [], 1.0)
        assert proc.poll() is None  # still serving
        assert _last_frame_no(port) > 0
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        proc.kill()
        os.close(master)


@pytest.mark.slow  # a subprocess or a served session of several seconds
def test_demo_view_feeds_the_scripted_grasp(tmp_path):
    from vgrasp.demo import run_demo

    feed = ViewFeed(keep=True)
    r = run_demo(tmp_path, view=feed)
    roles = [n["role"] for n in feed.scene["nodes"]]
    assert roles.count("object") == 1 and roles.count("table") == 1 and roles.count("hand") == 16
    assert feed.frame_no == r["frames"]
    assert any(e["event"] == "attach" and e["object_name"] == "ball" for e in feed.events) == r["attached"]


def test_enter_vr_presents_the_scene_under_an_emulated_headset(browser, tmp_path):
    """WebXR under iwer (an emulated Meta Quest 3 runtime, npm package, tests/assets/iwer): the page's VRButton
    offers ENTER VR, the click starts an immersive session, three.js presents and keeps rendering frames."""
    iwer = (Path(__file__).parent / "assets" / "iwer" / "iwer.min.js").read_text(encoding="utf-8")
    feed = ViewFeed(keep=True)
    replay(recording("pinch.json.lz"), hand="right", scene="pinch_demo", view=feed)
    out = write_export(feed.kept, tmp_path / "pinch.html")
    ctx = browser.new_context(viewport=VIEWPORT)
    # forceInstall: chromium has a navigator.xr of its own (with no device behind it)
    ctx.add_init_script(iwer + "\n;new IWER.XRDevice(IWER.metaQuest3).installRuntime({ forceInstall: true });")
    page = ctx.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(out.as_uri())
    _wait_scene(page)
    page.wait_for_function("document.getElementById('VRButton').textContent === 'ENTER VR'", timeout=10000)
    page.click("#VRButton")
    page.wait_for_function("window.vgrasp.xrPresenting()", timeout=10000)
    start = page.evaluate("window.vgrasp.xrFramesAtStart")
    page.wait_for_function(f"window.vgrasp.rendered > {start} + 3", timeout=20000)  # frames in the session
    rgb = _pixels(page)
    assert _count(rgb, (VIEWPORT["width"] // 2, VIEWPORT["height"] - 30), _is_background) >= MIN_PIXELS  # the floor
    assert page.inner_text("#VRButton") == "EXIT VR"
    assert not errors, errors
    ctx.close()


def test_grasps_out_adds_a_browsable_view_of_every_candidate(browser, tmp_path):
    from vgrasp.cli import main

    out = tmp_path / "g"
    assert main(["grasps", "sphere", "--n", "4", "--out", str(out), "--json"]) == 0
    records = [json.loads(line) for line in (out / "candidates.jsonl").read_text().splitlines()]
    ctx, requests = _offline(browser)
    page = ctx.new_page()
    page.goto((out / "view.html").as_uri())
    _wait_scene(page)
    page.click("#pause")
    assert page.evaluate("Number(document.getElementById('timeline').max)") == len(records) - 1
    for i, r in enumerate(records):  # each candidate: its verdict, its reasons, its physics outcome
        page.evaluate(f"(() => {{ const t = document.getElementById('timeline'); t.value = '{i}'; "
                      "t.dispatchEvent(new Event('input')); })()")
        text = page.inner_text("#hud")
        assert f"candidate #{r['index']}" in text and ("accepted" if r["accepted"] else "rejected") in text
        assert r["rules"]["reasons"][0] in text and "physics:" in text
    rgb = _pixels(page)
    assert _count(rgb, page.evaluate("window.vgrasp.project('object')"), _is_red) >= MIN_PIXELS
    assert all(u.startswith(LOCAL) for u in requests), requests
    ctx.close()


def test_a_pause_is_marked_in_the_last_frame_at_once():
    """The page sees its pause without waiting for a next frame (a replay may have ended): the last frame's
    header flag flips and the frame counts as new to the server; the frame itself and its index stay."""
    from vgrasp.view.feed import pack_frame

    feed = ViewFeed()
    feed.latest = pack_frame(0.5, 3, [0.0] * 7, np.zeros((2, 21, 3)), [])
    before, version = feed.latest, feed.frame_version
    assert feed.command('{"cmd": "pause"}')
    head = np.frombuffer(feed.latest[:32], "<f4")
    assert head[6] == 1.0 and head[2] == 3.0 and feed.latest[32:] == before[32:]
    assert feed.frame_version == version + 1 and feed.frame_no == 0
    assert feed.command('{"cmd": "resume"}')
    assert np.frombuffer(feed.latest[:32], "<f4")[6] == 0.0 and feed.frame_version == version + 2
