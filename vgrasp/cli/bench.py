"""``vgrasp bench``: per-frame cost of the pipeline against the physics alone, and other speeds."""
from __future__ import annotations

import sys

from ._common import print_json


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="measure the per-frame pipeline against stepSimulation alone (same run, same scene)",
        description="Benchmarks, each against a baseline measured in the same run: the cost of one "
        "tracking frame through the whole pipeline (parse, validate, filter, retarget, drive, physics "
        "substeps, health check, contact read-out) vs stepSimulation alone with the same substeps; "
        "the ratio and the real-time factor at 110 Hz tracking; plus the other components' speeds. "
        "Key 'accelerated' says whether the compiled fast path (vgrasp._accel) ran; set VGRASP_PURE=1 "
        "to measure the pure-Python reference instead.",
    )
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..bench import run_all

    def note(what: str) -> None:
        if not args.json:
            print(f"measuring {what} ...", file=sys.stderr)

    r = run_all(progress=note)
    if args.json:
        print_json(r)
        return 0
    print(f"frame pipeline      {r['frame_us']:9.1f} µs/frame  ({r['steps_per_frame']:.2f} physics steps/frame)")
    print(f"stepSimulation only {r['raw_step_us']:9.1f} µs/frame")
    print(f"ratio               {r['ratio']:9.3f}  (target ≤ 1.2)")
    print(f"real-time factor    {r['realtime_factor']:9.1f}× at 110 Hz tracking (target ≥ 10)")
    if not r["accelerated"]:
        from ..accel import reason

        print(f"(compiled fast path not in use: {reason})")
    for k, v in r.items():
        if k not in ("frame_us", "raw_step_us", "ratio", "realtime_factor", "steps_per_frame", "accelerated"):
            print(f"{k:20s}{v}")
    return 0
