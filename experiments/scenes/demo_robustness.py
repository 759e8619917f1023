"""How robust a demo scene is: replay its recording with the object shifted on a grid of small offsets.

For every offset (dx, dy, dz) in {-d, 0, +d}^3 (dz moves the table top, and the object stood on it, with
it) the recording is replayed with the shifted scene and judged as ``tests/test_session.py`` judges the
shipped one (its ``shifted`` and ``judge``): the expected number of holds, each inside one of the device's gesture phases (± 0.3 s), one
released by the hand opening. Prints one line per offset and the pass count (docs/sessions.md quotes it).

    PYTHONPATH=$PWD python experiments/scenes/demo_robustness.py grab.json.lz grab_demo 2 [--step-mm 1]
"""
from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from conftest import recording  # noqa: E402
from test_session import device_phases, judge, shifted  # noqa: E402
from vgrasp.objects.scenes import load_scene  # noqa: E402
from vgrasp.replay import replay  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("scene")
    ap.add_argument("holds", type=int)
    ap.add_argument("--step-mm", type=float, default=1.0)
    ap.add_argument("--axes", default="xyz", help="which axes to shift (default xyz)")
    args = ap.parse_args(argv)
    path = recording(args.recording)
    scene = load_scene(args.scene)
    phases = device_phases(path)
    d = args.step_mm / 1000.0
    steps = [(-d, 0.0, d) if ax in args.axes else (0.0,) for ax in "xyz"]
    passed = total = 0
    for dx, dy, dz in itertools.product(*steps):
        ok, got = judge(replay(path, hand="right", scene=shifted(scene, dx, dy, dz)).report, phases, args.holds)
        passed += ok
        total += 1
        t0 = phases[0][0]
        print(f"{dx*1e3:+.1f} {dy*1e3:+.1f} {dz*1e3:+.1f} mm  {'ok ' if ok else 'BAD'}  "
              + " ".join(f"{a - t0:.2f}-{b - t0:.2f}" for a, b, _ in got), flush=True)
    print(f"{args.scene}: {passed}/{total} offsets pass (step {args.step_mm} mm, axes {args.axes})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
