"""``vgrasp replay FILE``: drive the physics hand through a recording and report its accuracy."""
from __future__ import annotations

from ..observe import progress_observer
from ..errors import InputError
from . import policy
from ._common import print_json, progress
from ._view import linger, served


def register(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="drive the physics hand through a recording headless and report accuracy",
        description="Replay a Leap recording (LeapJS .json/.json.lz, layouts 0.1 and 2, or vgrasp's own "
        "format) through the calibrated physics hand, headless. Reports frames read/valid/dropped by reason, "
        "the thumb metacarpal length, the kinematic error (FK of retargeted angles vs recorded joints) and "
        "the tracking error (simulated vs recorded fingertips), and the real-time factor.",
    )
    p.add_argument("file", type=policy.input_file, help="recording to replay")
    policy.add_json(p)
    policy.add_hand(p)
    policy.add_hands_collide(p)
    p.add_argument("--scene", metavar="SCENE",
                   help="put a scene's objects in the world and let the grasp engine attach and release them: a "
                        "shipped scene (tabletop, gun, grab_demo, pinch_demo, ...) or a scene TOML file "
                        "(docs/sessions.md); adds scene, objects, events and tracking_error_in_contact_mm to the report")
    policy.add_view(p)
    p.add_argument("--export-html", metavar="OUT.html", default=None,
                   help="write the run as one self-contained HTML page that plays it back offline (docs/view.md)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..leap.playback import read_recording
    from ..objects.scenes import load_scene
    from ..replay import replay
    from ..sim.world import SimConfig

    policy.check_view(args)
    scene = load_scene(args.scene) if args.scene is not None else None  # a bad scene: exit 2 before the replay
    export = policy.out_file(args.export_html, suffixes=(".html",)) if args.export_html is not None else None
    rec = read_recording(args.file)
    policy.check_hand(rec.frames, args.hand, args.file)
    with served(args, pace=True, keep=export is not None) as (feed, server):
        with progress(f"replay {args.file}", enabled=not args.json and not args.view) as update:
            result = replay(args.file, hand=args.hand, recording=rec, scene=scene, observer=progress_observer(update),
                            view=feed, sim_config=SimConfig(hands_collide=args.hands_collide))
        r = result.report
        if feed is not None:
            r["view"] = {"frames": feed.frame_no, "publish_us_median": feed.view_cost_us()}
        if export is not None:
            from ..view.export import export_html

            export.partial.write_text(export_html(feed.kept, title=f"vgrasp replay {args.file}"), encoding="utf-8")
            export.commit()
            r["export_html"] = args.export_html
        if not r["frames"]["valid"]:  # no figure is ever reported for zero frames
            drops = ", ".join(f"{k} {v}" for k, v in r["frames"]["dropped"].items()) or "none"
            raise InputError(f"{args.file}: no valid frames to replay ({r['frames']['read']} read; dropped: {drops})")
        _show(args, r)
        linger(args, server)  # the end state stays in the browser (docs/view.md)
    return 0


def _show(args, r) -> None:
    """The report: JSON, or the human summary."""
    if args.json:
        print_json(r)
        return
    from rich.console import Console
    from rich.table import Table

    con = Console()
    con.print(f"[bold]{r['file']}[/bold]  layout {r['layout']}, {r['fps']:.1f} fps, {r['duration_s']:.2f} s")
    fr = r["frames"]
    drops = ", ".join(f"{k} {v}" for k, v in fr["dropped"].items()) or "none"
    con.print(f"frames: {fr['read']} read, {fr['valid']} valid; dropped: {drops}")
    con.print("hands: " + ", ".join(f"{h['side']} ({h['frames']} frames)" for h in r["hands"]))
    for h in r["calibration"]["per_hand"]:
        con.print(f"calibration {h['side']} id {h['hand_id']}: thumb metacarpal m = {h['thumb_metacarpal_mm']:.2f} mm")
    t = Table("error (mm)", "median", "p95", "max")
    for key, label in (("kinematic_error_mm", "kinematic (FK vs recorded joints)"),
                       ("tracking_error_mm", "tracking (sim vs recorded fingertips)")):
        e = r[key]
        t.add_row(label, f"{e['median']:.3f}", f"{e['p95']:.3f}", f"{e['max']:.3f}")
    con.print(t)
    from ..gestures.grab import DEVICE_ENTER, DEVICE_LEAVE

    g = r["gesture"]
    con.print(f"gesture agreement with the device's own strengths (on at ≥ {DEVICE_ENTER:g}, off below "
              f"{DEVICE_LEAVE:g}): "
              f"grab {_share(g['grab_agreement'])}, pinch {_share(g['pinch_agreement'])} of frames; "
              f"{len(g['events'])} engine events")
    if "scene" in r:
        _print_scene(con, r)
    ph = r["physics"]
    con.print(f"physics: {ph['steps']} steps, {ph['gaps']} long gaps, faults {ph['faults'] or 'none'}; "
              f"real-time factor {r['realtime_factor']}")


def _share(v) -> str:
    return "n/a (no device flag in the file)" if v is None else f"{100 * v:.1f} %"


def _print_scene(con, r) -> None:
    """The scene part of the human report: per object, then the engine's attach / release events."""
    from rich.table import Table

    e = r["tracking_error_in_contact_mm"]
    con.print(f"tracking error in contact (mm): median {e['median']:.3f}, p95 {e['p95']:.3f}, max {e['max']:.3f}")
    t = Table(f"scene {r['scene']}: object", "attached (s)", "max lift (mm)", "dropped")
    for o in r["objects"]:
        t.add_row(o["name"], f"{o['attached_s']:.3f}", f"{o['max_lift_mm']:.1f}", "yes" if o["dropped"] else "no")
    con.print(t)
    t0 = r["t_first_frame"]
    for ev in r["events"]:
        if ev["event"] in ("attach", "release", "snapback"):
            con.print(f"  {ev['t'] - t0:7.3f} s  {ev['side']:5s} {ev['event']:8s} {ev.get('object_name') or '':14s} {ev['reason']}")
