"""``vgrasp render``: video or PNG frames of a run (mono or stereo, with overlays), or a live window."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._common import print_json, progress


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stereo", action="store_true", help="left and right eye side by side (parallel axes, IPD apart)")
    p.add_argument("--out", help="FILE.mp4 (or .avi) for a video, else a folder of PNG frames "
                   "(default: vgrasp-render/<source>.mp4)")
    p.add_argument("--every", type=int, help="render every K-th tracking frame (default: ~30 video fps of sim time)")
    p.add_argument("--width", type=int, default=640, help="pixels per eye at the full FOV (default 640)")
    p.add_argument("--height", type=int, default=480, help="pixels per eye at the full FOV (default 480)")
    p.add_argument("--fov", type=float, default=40.0, help="full vertical field of view, degrees (default 40)")
    p.add_argument("--reduced-fov", type=float, help="render only this vertical FOV (degrees): fewer pixels at "
                   "the same pixel density, the seed's speed lever")
    p.add_argument("--keep-size", action="store_true", help="with --reduced-fov keep width×height (magnify instead of crop)")
    p.add_argument("--ipd-mm", type=float, default=63.0, help="interpupillary distance, mm (default 63)")
    p.add_argument("--renderer", choices=("auto", "tiny", "opengl"), default="auto",
                   help="auto: OpenGL/EGL when a GPU is present, else TinyRenderer")
    p.add_argument("--parallel-eyes", action="store_true", help="with --stereo: render the right eye in a second "
                   "process (a replica of the run; up to 2× faster with two idle cores)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the tracked (ghost) hand")
    p.add_argument("--no-overlays", action="store_true", help="no ghost hand, contacts or text")
    p.add_argument("--max-frames", type=int, help="stop after this many tracking frames")
    p.add_argument("--window", action="store_true", help="play it in an interactive PyBullet window instead "
                   "(keys: space pause, n step, g ghost hand, q quit); needs a display")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")


def register(sub) -> None:
    p = sub.add_parser(
        "render",
        help="video / PNG frames of a run, mono or stereo, with ghost hand, contacts and rule state",
        description="Render a run headless (PyBullet TinyRenderer on a CPU, OpenGL/EGL with a GPU) to an MP4 "
        "video or a folder of PNG frames: the head camera's view or both eyes side by side (--stereo), with the "
        "tracked hand as a ghost beside the physics hand, contact points and normals as arrows, and the FSM and "
        "rule states as text. `fov-curve` measures stereo and mono frames per second against field of view.",
    )
    s = p.add_subparsers(dest="source", required=True, metavar="SOURCE")
    d = s.add_parser("demo", help="the scripted reach-grasp-lift-open of `vgrasp demo`")
    _common(d)
    r = s.add_parser("replay", help="a Leap recording replayed through the calibrated physics hand")
    r.add_argument("file", help="recording (LeapJS .json/.json.lz or vgrasp's own format)")
    r.add_argument("--hand", choices=("right", "left"), help="only this hand (default: every hand)")
    _common(r)
    for name, what in (("grasps", "grasp candidates on an object"), ("shoot", "shooting trials")):
        x = s.add_parser(name, help=f"{what} (not renderable yet: no per-frame hook in that pipeline)")
        x.add_argument("rest", nargs=argparse.REMAINDER)
        x.add_argument("--json", action="store_true")
    f = s.add_parser("fov-curve", help="measure stereo/mono fps against FOV and resolution; plot a PNG")
    f.add_argument("--out", default="fps_vs_fov.png", help="PNG of the curve (default fps_vs_fov.png)")
    f.add_argument("--seconds", type=float, default=0.5, help="seconds per measured point (default 0.5)")
    f.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run)


def _config(args):
    from ..render.stereo import StereoConfig

    try:
        return StereoConfig(ipd_m=args.ipd_mm / 1000.0, width=args.width, height=args.height, fov_deg=args.fov,
                            reduced_fov_deg=args.reduced_fov, keep_pixel_density=not args.keep_size,
                            renderer=args.renderer)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _spec(args):
    from ..render.parallel import RunSpec

    return RunSpec("demo") if args.source == "demo" else RunSpec("replay", str(args.file), args.hand)


def _make_run(args):
    from ..render.runs import demo_run, replay_run

    if args.source == "demo":
        return demo_run
    path = Path(args.file)
    if not path.exists():
        raise InputError(f"{args.file}: no such file")
    from ..leap.playback import read_recording

    rec = read_recording(path)  # InputError on a bad file, before any window or video opens
    return lambda sim: replay_run(sim, path, hand=args.hand, recording=rec)


def run(args) -> int:
    if args.source in ("grasps", "shoot"):
        raise InputError(f"vgrasp render {args.source}: not supported yet (its pipeline has no per-frame hook); "
                         f"use `vgrasp render demo` or `vgrasp render replay FILE`")
    if args.source == "fov-curve":
        return _fov_curve(args)
    cfg = _config(args)
    if args.every is not None and args.every < 1:
        raise InputError(f"--every must be ≥ 1, got {args.every}")
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(f"--max-frames must be ≥ 1, got {args.max_frames}")
    make_run = _make_run(args)
    if args.window:
        from ..render.window import run_window

        r = run_window(make_run, ghost=not (args.no_ghost or args.no_overlays))
        if args.json:
            print_json(r)
        else:
            print(f"window closed after {r['frames']} frames")
        return 0
    return _render(args, cfg, make_run)


def _render(args, cfg, make_run) -> int:
    from ..render.movie import default_every, render_run
    from ..render.overlay import OverlayOptions
    from ..render.video import open_sink
    from ..sim.world import Sim

    out = Path(args.out) if args.out else Path("vgrasp-render") / f"{args.source}{'-stereo' if args.stereo else ''}.mp4"
    overlays = None if args.no_overlays else OverlayOptions(ghost=not args.no_ghost)
    if args.parallel_eyes and not args.stereo:
        raise InputError("--parallel-eyes needs --stereo")
    with Sim() as sim:
        run_ = make_run(sim)
        every = args.every or default_every(run_.rate_hz)
        n = len(run_.frames) if args.max_frames is None else min(args.max_frames, len(run_.frames))
        try:
            sink = open_sink(out, run_.rate_hz / every)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        with progress(f"render {args.source}", enabled=not args.json) as update, sink:
            if args.parallel_eyes:
                from ..render.parallel import render_run_parallel

                r = render_run_parallel(_spec(args), run_, sink, every=every, config=cfg, overlays=overlays,
                                        max_frames=n, on_frame=update)
            else:
                r = render_run(run_, sink, every=every, stereo=args.stereo, config=cfg, overlays=overlays,
                               max_frames=n, on_frame=update)
    r = {"source": args.source, "out": str(out), "format": "video" if out.suffix.lower() in (".mp4", ".avi") else "png",
         **r}
    if args.json:
        print_json(r)
        return 0
    print(f"vgrasp render {args.source}: {r['rendered']} {'stereo' if r['stereo'] else 'mono'} pictures "
          f"({r['size'][0]}×{r['size'][1]}) of {r['frames']} frames, every {r['every']} → {r['video_fps']} fps video")
    print(f"renderer {r['renderer']}: {r['render_fps']} pictures/s while rendering ({r['render_s']} s)")
    for e in r["events"]:
        print(f"  t={e['t']:9.3f} s  {e['event']:14s} {e['reason']}")
    print(f"written: {r['out']}")
    return 0


def _fov_curve(args) -> int:
    from ..render.fov_curve import fov_curve, plot_fov_curve

    if not (0 < args.seconds <= 60):
        raise InputError(f"--seconds must be in (0, 60], got {args.seconds}")
    with progress("fov curve", enabled=not args.json) as update:
        rows = fov_curve(seconds=args.seconds, on_point=update)
    plot_fov_curve(rows, args.out)
    rows = [{k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()} for r in rows]
    if args.json:
        print_json({"out": args.out, "points": rows})
        return 0
    print(f"{'mode':8s} {'eye px':>10s} {'fov':>5s} {'stereo fps':>11s} {'mono fps':>9s}  (wall; per CPU second)")
    for r in rows:
        print(f"{r['mode']:8s} {r['eye_width']:>4d}×{r['eye_height']:<5d} {r['fov_deg']:5.0f} "
              f"{r['stereo_fps']:11.2f} {r['mono_fps']:9.2f}  {r['stereo_cpu_fps']:8.2f} {r['mono_cpu_fps']:8.2f}")
    print(f"plot: {args.out}")
    return 0
