"""`vgrasp record` end to end through vgrasp.cli.main against the replay server."""
from __future__ import annotations

import pytest

import json
import socket
import time

from conftest import recording
from vgrasp.cli import main
from vgrasp.leap.compare import frames_equal
from vgrasp.leap.live import ReplayServer
from vgrasp.leap.playback import read_recording

FAST_FPS = 2000.0


@pytest.mark.slow
def test_record_live_json(tmp_path, capsys):
    src = recording("pinch-57fps.json.lz")
    out = tmp_path / "live.vgrasp"
    with ReplayServer(src, fps=FAST_FPS, drop_after=40) as srv:
        code = main(["record", "--live", srv.url, "--frames", "100", "--out", str(out), "--connect-timeout", "3", "--json"])
    assert code == 0
    stdout = capsys.readouterr().out
    result = json.loads(stdout)
    assert result["out"] == str(out) and result["frames"] == 100 and result["reconnects"] == 1
    assert stdout.count("\n") == 1
    back = read_recording(out)
    assert back.layout == "vgrasp" and len(back.frames) == 100 and back.metadata["url"] == srv.url
    expected = read_recording(src).frames[:100]
    assert all(frames_equal(a, b, atol=1e-12) for a, b in zip(back.frames, expected))


@pytest.mark.slow
def test_record_live_no_service_exit_2_one_line(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    code = main(
        ["record", "--live", f"ws://127.0.0.1:{port}/v6.json", "--frames", "5", "--out", str(tmp_path / "x"),
         "--connect-timeout", "0.4", "--json"]
    )
    assert code == 2 and time.monotonic() - t0 < 2.0
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "no Leap service answered within 0.4 s" in lines[0]


@pytest.mark.slow
def test_record_from_playback_file(tmp_path, capsys):
    src = recording("flapping.json.lz")
    out = tmp_path / "conv.vgrasp"
    assert main(["record", "--from", str(src), "--out", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    rec = read_recording(src)
    assert result["frames"] == len(rec.frames) and result["reconnects"] == 0 and result["layout"] == "0.1"
    back = read_recording(out)
    assert back.metadata["layout"] == "0.1" and back.metadata["leap_metadata"] == rec.metadata
    assert all(frames_equal(a, b, atol=1e-12) for a, b in zip(back.frames, rec.frames))


@pytest.mark.slow
def test_record_human_output_and_frame_limit(tmp_path, capsys):
    out = tmp_path / "c.vgrasp"
    assert main(["record", "--from", str(recording("grab.json.lz")), "--out", str(out), "--frames", "10"]) == 0
    assert "wrote 10 frames" in capsys.readouterr().out
    assert len(read_recording(out).frames) == 10


def test_record_bad_input_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json.lz"
    bad.write_text("not lz-string!")
    assert main(["record", "--from", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert main(["record", "--live", "ws://127.0.0.1:1/v6.json", "--out", str(tmp_path / "o")]) == 2  # no --frames
    assert main(["record", "--from", str(recording("grab.json.lz")), "--out", str(tmp_path / "no" / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and "not lz-string" in err[0] and "--frames" in err[1] and "does not exist" in err[2]
    # named by the command, not by the file --from read (only `render SOURCE` names a sub-command)
    assert all(line.startswith("vgrasp record: error: ") for line in err), err
