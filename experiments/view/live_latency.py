"""`vgrasp live --view` latency with a browser attached, against the stand-in Leap service at 110 Hz.

The shared grab recording is streamed by ReplayServer (looping) at 110 Hz from a process of its own, as a real
Leap service is (``--in-process``: in this process's threads instead, as this script first measured); the
live session (grab_demo scene, 110 warm-up frames) runs for SECONDS, alternately without the view and with
the view served and headless Debian chromium (Playwright, SwiftShader WebGL) showing it, RUNS times each.
Prints per run the session's latency_ms (frame read -> physics + engine + view publish done) and cpu_ms (the same
span in the session thread's CPU time: the rest is waiting for a core or the interpreter lock), the frames
accounting, the pose messages per second the page received, the browser's CPU seconds per second (all its
processes) and the load average; then the p99 ranges.

    PYTHONPATH=$PWD python experiments/view/live_latency.py [SECONDS] [RUNS] [--in-process]
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from conftest import recording  # noqa: E402
from idle_page import browser_cpu_s  # noqa: E402
from test_view import CHROMIUM, CHROMIUM_ARGS, VIEWPORT  # noqa: E402
from vgrasp.leap.live import ReplayServer  # noqa: E402
from vgrasp.session import run_live  # noqa: E402
from vgrasp.view.feed import ViewFeed  # noqa: E402
from vgrasp.view.server import ViewServer  # noqa: E402

FPS = 110.0
_SERVICE = """
import sys
from vgrasp.leap.live import ReplayServer
s = ReplayServer(sys.argv[1], fps=float(sys.argv[2]), loop=True).start()
print(s.url, flush=True)
sys.stdin.read()  # until the parent closes it
s.stop()
"""


class Service:
    """The stand-in Leap service: in a child process (default) or in this process."""

    def __init__(self, in_process: bool):
        path = recording("grab.json.lz")
        if in_process:
            self._srv = ReplayServer(path, fps=FPS, loop=True).start()
            self.url, self._proc = self._srv.url, None
        else:
            self._proc = subprocess.Popen([sys.executable, "-c", _SERVICE, str(path), str(FPS)], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
            self.url = self._proc.stdout.readline().strip()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._proc is None:
            self._srv.stop()
        else:
            self._proc.stdin.close()
            self._proc.wait(timeout=10)


def _keys(r: dict) -> dict:
    return {"latency_ms": r["latency_ms"], "cpu_ms": r["cpu_ms"], "frames": r["frames"], "read": r["read"], "dropped": r["dropped"],
            "warmup_frames": r["warmup_frames"], "filtered": r["filtered"]}


def baseline(seconds: float, in_process: bool) -> dict:
    """The same session without the view (no server, no browser)."""
    with Service(in_process) as leap:
        r = run_live(leap.url, scene="grab_demo", seconds=seconds, calibration_frames=110)
    return {**_keys(r), "load": round(os.getloadavg()[0], 2)}


def with_view(browser, seconds: float, in_process: bool) -> dict:
    feed = ViewFeed()
    out: dict = {}
    with Service(in_process) as leap, ViewServer(feed) as view:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(view.url)
        run = threading.Thread(target=lambda: out.setdefault("r", run_live(
            leap.url, scene="grab_demo", seconds=seconds, calibration_frames=110, view=feed)))
        run.start()
        page.wait_for_function("window.vgrasp && window.vgrasp.sceneLoaded", timeout=60000)
        m0, t0 = page.evaluate("[window.vgrasp.messages, performance.now()]")
        c0 = browser_cpu_s()
        run.join()
        m1, t1 = page.evaluate("[window.vgrasp.messages, performance.now()]")
        c1 = browser_cpu_s()
        page.close()
    r = out["r"]
    return {**_keys(r), "page_messages_per_s": round((m1 - m0) / ((t1 - t0) / 1000), 1),
            "browser_cpu_s_per_s": round((c1 - c0) / ((t1 - t0) / 1000), 2),
            "view_publish_us": feed.view_cost_us(), "attaches": sum(e["event"] == "attach" for e in r["events"]),
            "load": round(os.getloadavg()[0], 2)}


def main(seconds: float = 10.0, runs: int = 3, in_process: bool = False) -> dict:
    from playwright.sync_api import sync_playwright

    got: dict = {"without_view": [], "with_view_and_browser": []}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        for _ in range(runs):
            for key, fn in (("without_view", lambda: baseline(seconds, in_process)),
                            ("with_view_and_browser", lambda: with_view(browser, seconds, in_process))):
                got[key].append(fn())
                print(json.dumps({key: got[key][-1]}), flush=True)
        browser.close()
    return {key: {"p99_ms": [min(r["latency_ms"]["p99"] for r in rs), max(r["latency_ms"]["p99"] for r in rs)],
                  "p50_ms": [min(r["latency_ms"]["p50"] for r in rs), max(r["latency_ms"]["p50"] for r in rs)],
                  "cpu_p99_ms": [min(r["cpu_ms"]["p99"] for r in rs), max(r["cpu_ms"]["p99"] for r in rs)],
                  "load": [min(r["load"] for r in rs), max(r["load"] for r in rs)]} for key, rs in got.items()}


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    s = float(args[0]) if args else 10.0
    n = int(args[1]) if len(args) > 1 else 3
    print(json.dumps({"service": "in process" if "--in-process" in sys.argv else "own process", "seconds": s,
                      "ranges": main(s, n, "--in-process" in sys.argv)}))
