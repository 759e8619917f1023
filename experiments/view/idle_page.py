"""What an idle page costs the browser: headless Debian chromium (SwiftShader WebGL) showing a finished replay.

The pinch replay runs with a feed (unpaced), then the page loads it and, after 1 s, the CPU time of every
process the browser runs as (this process's descendants' /proc/PID/stat utime + stime) is read over 5 s: nothing changes on the page, so the
canvas need not be drawn (docs/view.md).

    PYTHONPATH=$PWD python experiments/view/idle_page.py
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from conftest import recording  # noqa: E402
from test_view import CHROMIUM, CHROMIUM_ARGS, VIEWPORT, _wait_scene  # noqa: E402
from vgrasp.replay import replay  # noqa: E402
from vgrasp.view.feed import ViewFeed  # noqa: E402
from vgrasp.view.server import ViewServer  # noqa: E402

SECONDS = 5.0


def _stat(pid: str) -> list[str]:
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()  # fields from the state on


def browser_cpu_s() -> float:
    """CPU seconds used so far by this process's descendants (the browser Playwright started and its helpers)."""
    parent: dict[str, str] = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            parent[pid] = _stat(pid)[1]
        except OSError:  # gone meanwhile
            pass
    mine, grew = {str(os.getpid())}, True
    while grew:
        more = {pid for pid, pp in parent.items() if pp in mine} - mine
        grew = bool(more)
        mine |= more
    total = 0
    for pid in mine - {str(os.getpid())}:
        try:
            f = _stat(pid)
            total += int(f[11]) + int(f[12])  # utime, stime
        except OSError:
            pass
    return total / os.sysconf("SC_CLK_TCK")


def main() -> dict:
    from playwright.sync_api import sync_playwright

    feed = ViewFeed()
    replay(recording("pinch.json.lz"), hand="right", scene="pinch_demo", view=feed)
    with ViewServer(feed) as server, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(server.url)
        _wait_scene(page)
        page.wait_for_timeout(1000)
        c0, t0, r0 = browser_cpu_s(), time.monotonic(), page.evaluate("window.vgrasp.rendered")
        page.wait_for_timeout(SECONDS * 1000)
        cpu = (browser_cpu_s() - c0) / (time.monotonic() - t0)
        drawn = page.evaluate("window.vgrasp.rendered") - r0
        browser.close()
    return {"browser_cpu_s_per_s": round(cpu, 3), "draws": drawn, "seconds": SECONDS, "load": round(os.getloadavg()[0], 2)}


if __name__ == "__main__":
    print(json.dumps(main()))
