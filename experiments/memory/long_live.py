"""Peak memory of a live session against its length (docs/sessions.md "Long sessions in bounded memory").

A local stand-in Leap service (:class:`vgrasp.leap.live.ReplayServer`, ``loop=True``) streams a shared
recording over and over at ``--fps``; :func:`vgrasp.session.run_live` runs for each of the given numbers of
seconds in a fresh process, and the peak of what Python allocates during the session (tracemalloc; the
in-process server included, a constant) is printed with the frames judged, as JSON lines.

    PYTHONPATH=$PWD python experiments/memory/long_live.py 5 20 [--fps 400]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

SHARED = Path(__file__).resolve().parents[3] / "shared" / "leap-recordings"

CHILD = """
import json, sys, tracemalloc
from vgrasp.leap.live import ReplayServer
from vgrasp.session import run_live
path, fps, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
with ReplayServer(path, fps=fps, loop=True) as srv:
    tracemalloc.start()
    r = run_live(srv.url, seconds=seconds, calibration_frames=110, connect_timeout_s=10)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
print(json.dumps({"seconds": seconds, "frames": r["frames"], "read": r["read"], "dropped": r["dropped"],
                  "peak_traced_mb": round(peak / 2**20, 2), "latency_ms": r["latency_ms"]}))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seconds", type=float, nargs="+")
    ap.add_argument("--fps", type=float, default=400.0, help="the stand-in service's rate (frames/s)")
    ap.add_argument("--source", default="grab.json.lz")
    args = ap.parse_args(argv)
    for s in args.seconds:
        out = subprocess.run([sys.executable, "-c", CHILD, str(SHARED / args.source), str(args.fps), str(s)],
                             capture_output=True, text=True, check=True)
        print(out.stdout.strip(), flush=True)


if __name__ == "__main__":
    main()
