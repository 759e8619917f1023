"""Live Leap service client against the local replay server (127.0.0.1, ephemeral ports, bounded time)."""
from __future__ import annotations

import dataclasses
import itertools
import json
import socket
import threading
import time

import pytest
from websockets.sync.server import serve

from conftest import recording
from test_leap_playback import rec  # one cache of the parsed shared recordings
from vgrasp.errors import InputError
from vgrasp.leap.compare import frames_equal
from vgrasp.leap.live import LeapConnectionError, LiveLeap, ReplayServer
from vgrasp.leap.recording import RecordingWriter

FAST_FPS = 2000.0  # replay rate for tests, frames/s
TIMEOUT_S = 3.0  # generous per-test connect timeout; failures surface well within it



def take(live, n):
    return list(itertools.islice(live.frames(), n))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pinch-57fps.json.lz", "flapping.json.lz"])
def test_frames_arrive_equal_to_the_file(name):
    path = recording(name)
    expected = rec(name).frames
    with ReplayServer(path, fps=FAST_FPS) as srv:
        with LiveLeap(srv.url, connect_timeout_s=TIMEOUT_S) as live:
            got = take(live, len(expected))
        assert live.service_version == "vgrasp-replay" and live.reconnects == 0
        assert live.stream.dropped == {}
    assert len(got) == len(expected)
    assert all(frames_equal(a, b) for a, b in zip(got, expected))


@pytest.mark.slow
def test_reconnects_after_drops_and_loses_no_valid_frame():
    name = "waiting-short.json.lz"
    expected = rec(name).frames
    with ReplayServer(recording(name), fps=FAST_FPS, drop_after=30, drops=3) as srv:
        live = LiveLeap(srv.url, connect_timeout_s=TIMEOUT_S)
        got = take(live, len(expected))
        live.close()
        assert srv.connections == 4
    assert live.reconnects == 3
    assert all(frames_equal(a, b) for a, b in zip(got, expected))


@pytest.mark.slow
def test_replay_serves_own_format_files(tmp_path):
    src = rec("pinch-57fps.json.lz").frames[:40]
    out = tmp_path / "own.vgrasp"
    with RecordingWriter(out) as w:
        for f in src:
            w.write(f)
    with ReplayServer(out, fps=FAST_FPS) as srv, LiveLeap(srv.url, connect_timeout_s=TIMEOUT_S) as live:
        got = take(live, len(src))
    assert all(frames_equal(a, b, atol=1e-9) for a, b in zip(got, src))


@pytest.mark.slow
def test_loop_keeps_timestamps_increasing():
    name = "waiting-short.json.lz"
    n = len(rec(name).frames)
    with ReplayServer(recording(name), fps=FAST_FPS, loop=True) as srv:
        with LiveLeap(srv.url, connect_timeout_s=TIMEOUT_S) as live:
            got = take(live, 2 * n + 5)
        assert live.stream.dropped == {}
    ts = [f.timestamp for f in got]
    assert all(b > a for a, b in zip(ts, ts[1:]))


@pytest.mark.slow
def test_no_service_raises_within_the_timeout():
    url = f"ws://127.0.0.1:{free_port()}/v6.json"
    t0 = time.monotonic()
    with pytest.raises(LeapConnectionError, match="no Leap service answered within 0.4 s"):
        next(iter(LiveLeap(url, connect_timeout_s=0.4)))
    assert time.monotonic() - t0 < 0.4 + 1.0


@pytest.mark.slow
def test_service_gone_after_a_drop_raises_within_the_timeout():
    name = "grab.json.lz"
    srv = ReplayServer(recording(name), fps=FAST_FPS, drop_after=25).start()
    try:
        live = LiveLeap(srv.url, connect_timeout_s=0.5)
        it = live.frames()
        got = list(itertools.islice(it, 25))
        srv.stop()  # the service goes away for good
        t0 = time.monotonic()
        with pytest.raises(LeapConnectionError):
            next(it)
        assert time.monotonic() - t0 < 0.5 + 1.0
        assert len(got) == 25
    finally:
        srv.stop()


@pytest.mark.slow
def test_connected_but_silent_service_raises():
    """A service that handshakes but sends no frame (no device) must not hang the client."""
    stop = threading.Event()

    def handler(ws):
        ws.send(json.dumps({"serviceVersion": "2.3.1", "version": 6}))
        stop.wait(5)

    with serve(handler, "127.0.0.1", 0) as server:
        port = server.socket.getsockname()[1]
        threading.Thread(target=server.serve_forever, daemon=True).start()
        t0 = time.monotonic()
        with pytest.raises(LeapConnectionError, match="sent no frame"):
            next(iter(LiveLeap(f"ws://127.0.0.1:{port}/v6.json", connect_timeout_s=0.4)))
        assert time.monotonic() - t0 < 1.5
        stop.set()
        server.shutdown()


def test_wrong_protocol_version_is_a_clear_error():
    def handler(ws):
        ws.send(json.dumps({"serviceVersion": "1.0", "version": 1}))
        time.sleep(0.2)

    with serve(handler, "127.0.0.1", 0) as server:
        port = server.socket.getsockname()[1]
        threading.Thread(target=server.serve_forever, daemon=True).start()
        with pytest.raises(LeapConnectionError, match="protocol version 1, need 6"):
            next(iter(LiveLeap(f"ws://127.0.0.1:{port}/v6.json", connect_timeout_s=1.0)))
        server.shutdown()


@pytest.mark.slow
def test_garbage_messages_are_counted_not_fatal():
    good = rec("pinch.json.lz").frames
    raw = json.dumps({"timestamp": 1, "hands": "x"})

    def handler(ws):
        ws.send(json.dumps({"serviceVersion": "x", "version": 6}))
        ws.send("not json at all")
        ws.send(json.dumps({"event": {"type": "deviceEvent", "state": {"attached": True}}}))
        ws.send(raw)
        ws.send(json.dumps([1, 2]))
        from vgrasp.leap.protocol import frame_to_v6

        for f in good[:5]:
            ws.send(json.dumps(frame_to_v6(f)))
        time.sleep(0.5)

    with serve(handler, "127.0.0.1", 0) as server:
        port = server.socket.getsockname()[1]
        threading.Thread(target=server.serve_forever, daemon=True).start()
        live = LiveLeap(f"ws://127.0.0.1:{port}/v6.json", connect_timeout_s=TIMEOUT_S)
        got = take(live, 5)
        live.close()
        server.shutdown()
    assert len(got) == 5 and live.stream.dropped == {"malformed": 3}
    assert all(frames_equal(a, b, atol=1e-9) for a, b in zip(got, good))


@pytest.mark.slow
def test_bad_arguments():
    with pytest.raises(InputError, match="URL"):
        LiveLeap("http://127.0.0.1:6437/v6.json")
    with pytest.raises(InputError, match="timeout"):
        LiveLeap(connect_timeout_s=0)
    with pytest.raises(InputError, match="drop_after"):
        ReplayServer(recording("pinch.json.lz"), drop_after=0)


AFTER_RECONNECT = 60  # frames read on the new connection before the oversized test stops


def _served_with_an_oversized_message(max_message_bytes: int):
    """waiting-short served in a loop with an 8 MiB message (128 fragments of 64 KiB) before its 30th
    frame; reads until ``AFTER_RECONNECT`` frames have arrived on a reconnection (or twice the file
    without one). Returns the frames with the reconnect count at each, the client and tracemalloc's
    peak (bytes) over the session. The loop means the server never runs out: how many frames the
    first connection swallows while the client reconnects (a few at 2000 frames/s, the whole rest of
    the file once on a loaded CI machine) decides nothing."""
    import tracemalloc

    n = len(rec("waiting-short.json.lz").frames)
    chunk = "x" * (64 << 10)
    with ReplayServer(recording("waiting-short.json.lz"), fps=FAST_FPS, loop=True, inject={30: (chunk, 128)}) as srv:
        live = LiveLeap(srv.url, connect_timeout_s=TIMEOUT_S, max_message_bytes=max_message_bytes)
        got = []
        tracemalloc.start()
        try:
            for f in live.frames():
                got.append((live.reconnects, f))
                after = sum(1 for r, _ in got if r)
                if after >= AFTER_RECONNECT or (not live.reconnects and len(got) >= 2 * n):
                    break
        finally:
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            live.close()
    return got, live, peak


def _looped_equal(f, expected_by_id) -> bool:
    """``f`` is the file's frame of its id, but for the timestamp a loop shifts by whole laps."""
    e = expected_by_id[f.frame_id]
    return frames_equal(dataclasses.replace(f, timestamp=e.timestamp), e) and f.timestamp >= e.timestamp - 1e-9


@pytest.mark.slow
def test_an_oversized_message_is_refused_counted_and_the_session_goes_on():
    """A message over the cap costs no more than the cap in memory (the websockets layer refuses it
    from its length), is counted as ``oversized`` and the client reconnects and reads on. Measured peak
    (tracemalloc, client and in-process server together): 1.58 MiB with the 1 MiB cap, 104 MiB when the cap
    is raised above the message (read whole, then refused as malformed)."""
    expected = rec("waiting-short.json.lz").frames
    n = len(expected)
    ids = [f.frame_id for f in expected]
    by_id = {f.frame_id: f for f in expected}
    got, live, peak = _served_with_an_oversized_message(1 << 20)
    assert live.stream.dropped == {"oversized": 1} and live.reconnects == 1
    before = [f for r, f in got if not r]
    after = [f for r, f in got if r]
    # every frame before the message arrives on the first connection; the frames the server sent on it
    # before it saw the close are lost; the new connection then reads on without a gap
    assert [f.frame_id for f in before] == ids[:30]
    assert len(after) == AFTER_RECONNECT
    pos = [ids.index(f.frame_id) for f in after]
    assert all((b - a) % n == 1 for a, b in zip(pos, pos[1:])), pos
    assert all(_looped_equal(f, by_id) for f in before + after)
    ts = [f.timestamp for f in before + after]
    assert all(b > a for a, b in zip(ts, ts[1:]))
    assert peak < 2 << 20, peak
    got_big, live_big, peak_big = _served_with_an_oversized_message(16 << 20)  # read whole: malformed
    assert live_big.stream.dropped == {"malformed": 1} and live_big.reconnects == 0
    assert [f.frame_id for _, f in got_big] == ids + ids  # nothing lost, nothing reordered
    assert peak_big > 8 << 20, peak_big


def test_message_cap_must_be_positive():
    with pytest.raises(InputError, match="max message size"):
        LiveLeap(max_message_bytes=0)
