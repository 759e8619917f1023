"""Peak memory of ``vgrasp replay`` against the length of an own-format recording (docs/sessions.md).

Builds an own-format file of N frames by concatenating a shared recording with itself (each lap's timestamps
shifted by the file's span plus one frame period, the hand id kept: one long track), then replays it in a
fresh process and prints the peak of the memory Python allocates during the replay (``tracemalloc``; it
slows the replay, so the real-time factor printed is lower than without it), the process's peak resident
memory (``resource.getrusage(...).ru_maxrss``: PyBullet's start-up dominates it, ~150 MB), the replay's
real-time factor and the frame counts, as JSON lines.

    PYTHONPATH=$PWD python experiments/memory/long_replay.py 1000 16000
    PYTHONPATH=$PWD python experiments/memory/long_replay.py 1000 --source flapping.json.lz
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

SHARED = Path(__file__).resolve().parents[3] / "shared" / "leap-recordings"


def build(source: Path, n: int, out: Path) -> None:
    """Write ``n`` frames of ``source`` looped (timestamps continued) to ``out`` in the own format."""
    from vgrasp.leap.frame import Frame
    from vgrasp.leap.playback import read_recording
    from vgrasp.leap.recording import RecordingWriter

    frames = read_recording(source).frames
    period = (frames[-1].timestamp - frames[0].timestamp) / max(len(frames) - 1, 1)
    span = frames[-1].timestamp - frames[0].timestamp + period
    with RecordingWriter(out, metadata={"source": f"{source.name} looped to {n} frames"}) as w:
        for i in range(n):
            lap, k = divmod(i, len(frames))
            f = frames[k]
            w.write(Frame(timestamp=f.timestamp + lap * span, frame_id=i, hands=f.hands))


CHILD = """
import json, resource, sys, tracemalloc
from vgrasp.replay import replay
tracemalloc.start()
r = replay(sys.argv[1]).report
peak = tracemalloc.get_traced_memory()[1]
print(json.dumps({"peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
                  "peak_traced_mb": round(peak / 2**20, 2),
                  "realtime_factor": r["realtime_factor"], "frames": r["frames"],
                  "tracking_error_mm": r["tracking_error_mm"], "kinematic_error_mm": r["kinematic_error_mm"]}))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("lengths", type=int, nargs="+", help="frames per file")
    ap.add_argument("--source", default="grab.json.lz", help="shared recording to loop (default grab.json.lz)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.lengths:
            path = Path(tmp) / f"long-{n}.jsonl"
            build(SHARED / args.source, n, path)
            out = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, check=True)
            row = json.loads(out.stdout)
            row.update(n=n, file_mb=round(path.stat().st_size / 2**20, 1), source=args.source)
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
