"""``vgrasp demo``: the main job in one command — a scripted hand grasps, lifts and releases a ball."""
from __future__ import annotations

from ..observe import progress_observer
from . import policy
from ._common import print_json, progress
from ._view import linger, served


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="scripted hand grasps a ball over a table: physics, rules, events, a picture",
        description="Run the demo headless: a scripted hand (generated in code) reaches over a table, "
        "closes on a ball, the grasp engine attaches it when the rules hold, the hand lifts it and opens. "
        "Prints a short report and writes a PNG of the grasp with its contact normals.",
    )
    policy.add_out_dir(p, "vgrasp-demo", "output folder of the pictures")
    policy.add_json(p)
    policy.add_view(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..demo import run_demo

    policy.check_view(args)
    out = policy.out_dir(args.out, "demo", fresh=args.fresh)
    with served(args, pace=True) as (feed, server):
        with progress("demo", enabled=not args.json and not args.view) as update:
            r = run_demo(out.stage, observer=progress_observer(update), view=feed)
        out.commit()
        _show(args, _relocate(r, out))
        linger(args, server)  # the end state stays in the browser (docs/view.md)
    return 0


def _show(args, r) -> None:
    if args.json:
        print_json(r)
        return
    print(f"vgrasp demo — {r['frames']} frames ({r['duration_s']} s of scripted hand motion), "
          f"rules: Rule 2 pairing '{r['config']['pairing']}', θ = {r['config']['angle_deg']}°")
    for e in r["events"]:
        print(f"  t={e['t']:6.3f} s  {e['event']:14s} {e['reason']}")
    print(f"attached: {'yes, with ' + ', '.join(r['attach_fingers']) if r['attached'] else 'no'}; "
          f"ball lifted {r['lift_mm']} mm")
    print(f"physics hand tracking error: median {r['tracking_error_mm']['median']} mm, "
          f"p95 {r['tracking_error_mm']['p95']} mm; {r['realtime_factor']}× real time")
    print(f"picture: {r['picture']}")
    for line in r["shooting"]["lines"]:
        print(line)


def _relocate(obj, out):
    """The report with staged paths replaced by where the files now are."""
    stage = str(out.stage)
    if isinstance(obj, str):
        return obj.replace(stage, str(out.path))
    if isinstance(obj, dict):
        return {k: _relocate(v, out) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_relocate(v, out) for v in obj]
    return obj
