"""``vgrasp live``: put a hand in — the live Leap service drives the physics hand among a scene's objects."""
from __future__ import annotations

import signal
import sys

from ..errors import InputError
from ..hand.calibrate import DEFAULT_CALIBRATION_FRAMES, MIN_FRAMES
from ..leap.live import DEFAULT_CONNECT_TIMEOUT_S, DEFAULT_MAX_MESSAGE_BYTES, DEFAULT_URL
from . import policy
from ._common import print_json
from ._view import linger, served

#: Engine events printed as they happen (the others — rules_failing, gesture_enter/leave — are in the JSON).
PRINTED_EVENTS = ("attach", "release", "snapback", "tracking_lost")


def register(sub) -> None:
    p = sub.add_parser(
        "live", help="live session: the Leap service drives the physics hand; the engine grasps a scene's objects",
        description="Connect to the live Leap service (WebSocket protocol v6), calibrate the user's hand from a "
        "short warm-up (hold the hand over the device, open and close it), then drive the physics hand among the "
        "scene's objects and let the grasp engine attach and release them, printing its decisions as they "
        "happen, until Ctrl-C or --seconds. A dropped service is reconnected; a silent one, or one without hands, "
        "shows 'waiting for hands'. --record FILE writes the session's frames (vgrasp's own format, with the "
        "hand models used): `vgrasp replay FILE --scene SCENE` gives the same events.")
    p.add_argument("--url", default=DEFAULT_URL, help=f"Leap service (default {DEFAULT_URL})")
    p.add_argument("--scene", default="tabletop", metavar="SCENE",
                   help="shipped scene name (tabletop, gun, grab_demo, pinch_demo) or a scene TOML file "
                        "(default tabletop; docs/sessions.md)")
    p.add_argument("--seconds", type=policy.number(0, open_min=True), default=None, metavar="S",
                   help="stop after S seconds of session (after the warm-up); default: until Ctrl-C")
    p.add_argument("--record", metavar="FILE", default=None, help="write the session's frames to FILE as they arrive")
    policy.add_view(p)
    policy.add_hands_collide(p)
    policy.add_hand(p, what="the hand the warm-up calibrates (default: the first hand seen; the other keeps its default model)")
    p.add_argument("--calibration-frames", type=policy.count(0), default=DEFAULT_CALIBRATION_FRAMES, metavar="N",
                   help=f"warm-up frames of that hand (default {DEFAULT_CALIBRATION_FRAMES} = 1 s at 110 Hz); 0 = no "
                        f"warm-up, the default hand model; otherwise at least {MIN_FRAMES}")
    p.add_argument("--connect-timeout", type=policy.number(0, open_min=True), default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                   help=f"give up (exit 2) when no Leap service answers with a frame within S seconds at the start "
                        f"(default {DEFAULT_CONNECT_TIMEOUT_S:g}); later silences are waited for")
    p.add_argument("--max-message-bytes", type=policy.count(1), default=DEFAULT_MAX_MESSAGE_BYTES, metavar="B",
                   help=f"refuse (count as dropped 'oversized', reconnect) a message over B bytes "
                        f"(default {DEFAULT_MAX_MESSAGE_BYTES} = 1 MiB; Leap frames are tens of kB)")
    policy.add_json(p, "at the end (events go to stderr)")
    p.set_defaults(func=run)


def _check(args) -> None:
    n = args.calibration_frames
    if n != 0 and n < MIN_FRAMES:
        raise InputError(f"--calibration-frames must be 0 or at least {MIN_FRAMES}, got {n}")
    policy.check_view(args)


def run(args) -> int:
    from ..objects.scenes import load_scene
    from ..sim.world import SimConfig
    from ..session import run_live

    _check(args)
    scene = load_scene(args.scene)
    # checked before connecting; the frames written before a crash or a kill are kept (keep_partial)
    record = policy.out_file(args.record, keep_partial=True) if args.record is not None else None
    out = sys.stderr if args.json else sys.stdout
    t0: list = [None]

    def say(text: str, stream=sys.stderr) -> None:
        print(text, file=stream, flush=True)

    def on_notice(kind: str, info: dict) -> None:
        if kind == "calibrating":
            say(f"calibrating the {info['side']} hand from its next {info['frames']} frames: hold it over the "
                f"device, open and close it")
        elif kind == "calibrated":
            why = f" ({info['reason']})" if info.get("reason") else ""
            say(f"hand model: {info['model']}, thumb metacarpal m = {info['thumb_metacarpal_mm']:.2f} mm{why}")
        elif kind == "started":
            t0[0] = info["t_first_frame"]
            say(f"scene {scene.name}: " + ", ".join(o.name for o in scene.objects) + " — grasp away"
                + ("" if args.seconds else " (Ctrl-C ends)"))
        elif kind == "waiting":
            say(f"waiting for hands ({info['reason']})")
        elif kind == "hands":
            say("hands again")

    def on_event(e: dict) -> None:
        if e["event"] in PRINTED_EVENTS:
            t = e["t"] - (t0[0] or e["t"])
            print(f"{t:8.3f} s  {e['side']:5s} {e['event']:9s} {e.get('object_name') or '':14s} {e['reason']}",
                  file=out, flush=True)

    stop = {"requested": False}

    def on_sigint(signum, frame):  # first Ctrl-C: end the session and report; a second one interrupts
        if stop["requested"]:
            raise KeyboardInterrupt
        stop["requested"] = True

    with served(args, pace=False) as (feed, server):
        previous = signal.signal(signal.SIGINT, on_sigint)
        try:
            r = run_live(args.url, scene=scene, seconds=args.seconds, record=None if record is None else record.partial, side=args.hand,
                         calibration_frames=args.calibration_frames, connect_timeout_s=args.connect_timeout,
                         max_message_bytes=args.max_message_bytes, sim_config=SimConfig(hands_collide=args.hands_collide),
                         on_event=on_event, on_notice=on_notice, should_stop=lambda: stop["requested"], view=feed)
            if feed is not None:
                r["view"] = {"frames": feed.frame_no, "publish_us_median": feed.view_cost_us()}
        finally:
            signal.signal(signal.SIGINT, previous)
        if record is not None:
            record.commit()
            r["record"] = args.record
        _show(args, r)
        # the end state stays in the browser (docs/view.md); not by default after a Ctrl-C ended the session
        linger(args, server, stopped_by_user=stop["requested"])
    return 0


def _show(args, r) -> None:
    if args.json:
        print_json(r)
        return
    lat = r["latency_ms"]
    held = ", ".join(f"{o['name']} {o['attached_s']:.2f} s" for o in r["objects"] if o["attached_s"] > 0) or "nothing"
    print(f"{r['frames']} frames in {r['seconds']:.1f} s, {r['reconnects']} reconnect(s); latency p50 "
          f"{lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms, max {lat['max']:.2f} ms; held: {held}"
          + (f"; recorded to {r['record']}" if r["record"] else ""))
