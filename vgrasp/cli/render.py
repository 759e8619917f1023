"""``vgrasp render``: video or PNG frames of a run (mono or stereo, with overlays), or a live window."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..config import MAX_FRICTION
from ..errors import InputError
from ..observe import progress_observer
from . import policy
from ._common import print_json, progress

#: Video containers ``--out`` may name (others are refused, not silently a folder of PNGs).
VIDEO_SUFFIXES = (".mp4", ".avi")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--stereo", action="store_true", help="left and right eye side by side (parallel axes, IPD apart)")
    p.add_argument("--out", help="FILE.mp4 (or .avi) for a video, or a folder name without a suffix for PNG "
                   "frames (default: vgrasp-render/<source>.mp4); an interrupted video is left as FILE.partial.mp4")
    p.add_argument("--fresh", action="store_true", help="with a PNG folder: clear it first")
    p.add_argument("--every", type=policy.count(1), help="render every K-th tracking frame (default: ~30 video fps of sim time)")
    p.add_argument("--width", type=policy.count(16), default=640, help="pixels per eye at the full FOV (default 640)")
    p.add_argument("--height", type=policy.count(16), default=480, help="pixels per eye at the full FOV (default 480)")
    p.add_argument("--fov", type=policy.number(0, 180, open_min=True, open_max=True), help="full vertical field of view, degrees (default 40; shoot 30)")
    p.add_argument("--reduced-fov", type=policy.number(0, 180, open_min=True, open_max=True), help="render only this vertical FOV (degrees): fewer pixels at "
                   "the same pixel density, the seed's speed lever")
    p.add_argument("--keep-size", action="store_true", help="with --reduced-fov keep width×height (magnify instead of crop)")
    p.add_argument("--ipd-mm", type=policy.number(0, open_min=True), default=63.0, help="interpupillary distance, mm (default 63)")
    p.add_argument("--renderer", choices=("auto", "tiny", "opengl"), default="auto",
                   help="auto: OpenGL/EGL when a GPU is present, else TinyRenderer (opengl falls back to "
                   "TinyRenderer when it cannot start, and says so)")
    p.add_argument("--parallel-eyes", action="store_true", help="with --stereo: render the right eye in a second "
                   "process (a replica of the run; up to 2× faster with two idle cores)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the tracked (ghost) hand")
    p.add_argument("--no-overlays", action="store_true", help="no ghost hand, contacts or text")
    p.add_argument("--max-frames", type=policy.count(1), help="stop after this many tracking frames (shoot, grasps: written "
                   "pictures)")
    p.add_argument("--window", action="store_true", help="play it in an interactive PyBullet window instead "
                   "(keys: space pause, n step, g ghost hand, q quit); needs a display")
    policy.add_json(p)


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
    r.add_argument("file", type=policy.input_file, help="recording (LeapJS .json/.json.lz or vgrasp's own format)")
    policy.add_hand(r)
    _common(r)
    g = s.add_parser("grasps", help="grasp candidates of an object in the physics ground truth: the hand closing, "
                     "the support removed, the shakes, with contact normals",
                     description="Generate grasp candidates of OBJECT (as `vgrasp grasps`) and run the chosen ones "
                     "through the physics ground truth (close on the support, support removed, hold, shake x/y/z), "
                     "rendering every K-th physics step (default: real time at 30 fps) with contact points and "
                     "normals, the object's slip in the palm frame and the phase. The outcomes are the unrendered "
                     "ones'.")
    g.add_argument("object", metavar="OBJECT", help="object name or path (as `vgrasp grasps`)")
    g.add_argument("--candidates", type=policy.count(0), nargs="+", default=[0], metavar="I",
                   help="candidate indices to run, one after another (default 0)")
    policy.add_seed(g, 0, "candidate RNG seed (as `vgrasp grasps`)")
    policy.add_hand(g, "right", "hand model (default right)")
    g.add_argument("--physics-friction", type=policy.number(0, MAX_FRICTION), metavar="MU", help="μ in physics (default: the material's μ)")
    _common(g)
    h = s.add_parser("shoot", help="a shooting trial: the arm world from behind the arm, the grasp in the hand world",
                     description="Run one subject × mode of the shooting trial (as `vgrasp shoot`) and render it: "
                     "the arm world from behind the Baxter arm looking at the target (aim line, hits, time), with "
                     "a detail panel (mono: beside it; stereo: an inset) showing the hand world with the engine's "
                     "overlays during the gesture grasp, then a to-scale close-up of the target face. The shot "
                     "records are the unrendered trial's.")
    h.add_argument("config", nargs="?", type=policy.input_file, help="shooting config TOML (default: the built-in seed 001 protocol)")
    h.add_argument("--mode", choices=("gesture", "handle"), default="gesture", help="default gesture")
    h.add_argument("--shots", type=policy.count(1), default=3, help="operations (default 3)")
    policy.add_seed(h, None, "protocol seed (default: the config's, 1)")
    h.add_argument("--subject", type=policy.count(0), default=0, help="simulated subject number (default 0)")
    h.add_argument("--grasp", choices=("engine", "none"), help="gesture mode: 'none' starts with the gun held")
    _common(h)
    f = s.add_parser("fov-curve", help="measure stereo/mono fps against FOV and resolution; plot a PNG")
    f.add_argument("--out", default="fps_vs_fov.png", help="PNG of the curve (default fps_vs_fov.png)")
    f.add_argument("--seconds", type=policy.number(0, 60, open_min=True), default=0.5,
                   help="seconds per measured point, in (0, 60] (default 0.5)")
    policy.add_json(f)
    p.set_defaults(func=run)


def _config(args):
    from ..render.stereo import StereoConfig

    fov = args.fov
    if fov is None:
        from ..render.shoot import ARM_FOV_DEG

        fov = ARM_FOV_DEG if args.source == "shoot" else 40.0
    try:
        return StereoConfig(ipd_m=args.ipd_mm / 1000.0, width=args.width, height=args.height, fov_deg=fov,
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
    from ..leap.playback import read_recording

    rec = read_recording(path)  # InputError on a bad file, before any window or video opens
    policy.check_hand(rec.frames, args.hand, args.file)
    return lambda sim: replay_run(sim, path, hand=args.hand, recording=rec)


def run(args) -> int:
    if args.source == "fov-curve":
        return _fov_curve(args)
    cfg = _config(args)
    if args.source in ("grasps", "shoot"):
        return _render_source(args, cfg)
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

    overlays = None if args.no_overlays else OverlayOptions(ghost=not args.no_ghost)
    if args.parallel_eyes and not args.stereo:
        raise InputError("--parallel-eyes needs --stereo")
    target, sink_path, out = _output(args)
    with Sim() as sim:
        run_ = make_run(sim)
        every = args.every or default_every(run_.rate_hz)
        n = len(run_.frames) if args.max_frames is None else min(args.max_frames, len(run_.frames))
        try:
            sink = open_sink(sink_path, run_.rate_hz / every)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        with progress(f"render {args.source}", enabled=not args.json) as update, sink:
            if args.parallel_eyes:
                from ..render.parallel import render_run_parallel

                r = render_run_parallel(_spec(args), run_, sink, every=every, config=cfg, overlays=overlays,
                                        max_frames=n, observer=progress_observer(update))
            else:
                r = render_run(run_, sink, every=every, stereo=args.stereo, config=cfg, overlays=overlays,
                               max_frames=n, observer=progress_observer(update))
    target.commit()
    _renderer_note(args, r)
    r = {"source": args.source, "out": str(out), "format": "video" if out.suffix.lower() in VIDEO_SUFFIXES else "png",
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


def _output(args):
    """The render's output, checked before anything runs: ``(target, path the sink writes, final path)``.

    A ``.mp4`` / ``.avi`` name is a video (written as NAME.partial.SUFFIX, renamed when complete; an
    existing folder of that name is refused); a name without a suffix, or an existing folder whose name
    is not a video's, a folder of PNG frames under the folder policy; any other suffix is refused
    rather than silently becoming a folder.
    """
    default = args.out is None
    out = Path(args.out) if args.out else Path("vgrasp-render") / f"{args.source}{'-stereo' if args.stereo else ''}.mp4"
    if out.suffix.lower() in VIDEO_SUFFIXES:
        f = policy.out_file(out, parents=default, keep_partial=True)
        return f, f.partial, out
    if out.suffix and not out.is_dir():
        raise InputError(f"{out}: a video must end in {' or '.join(VIDEO_SUFFIXES)}; name a folder of PNG frames "
                         f"without a suffix")
    d = policy.out_dir(out, f"render {args.source}", fresh=args.fresh)
    return d, d.stage, out


def _renderer_note(args, r: dict) -> None:
    """``--renderer opengl`` that had to fall back: one line on stderr, never silence."""
    if args.renderer == "opengl" and r.get("renderer") not in (None, "opengl"):
        import sys

        from ..render.stereo import gpu_present

        why = "EGL could not start" if gpu_present() else "no GPU device"
        print(f"vgrasp render {args.source}: note: --renderer opengl unavailable ({why}); rendered with "
              f"{r.get('renderer')}", file=sys.stderr)


def _shoot_config(args):
    from dataclasses import replace

    from ..tasks.shooting import ShootingConfig

    try:
        cfg = ShootingConfig.from_toml(args.config) if args.config else ShootingConfig()
        over = {"subjects": max(cfg.subjects, args.subject + 1),
                "shots": args.shots, "modes": (args.mode,)}
        if args.seed is not None:
            over["seed"] = args.seed
        if args.grasp is not None:
            over["grasp"] = args.grasp
        return replace(cfg, **over)
    except (ValueError, TypeError) as exc:
        raise InputError(str(exc)) from None


def _render_source(args, cfg) -> int:
    """``vgrasp render shoot`` / ``vgrasp render grasps OBJECT``: their pipelines run unchanged, observed."""
    from ..render.overlay import OverlayOptions
    from ..render.video import open_sink

    if args.window:
        raise InputError(f"--window is not available for `vgrasp render {args.source}`; render to a file")
    if args.parallel_eyes:
        raise InputError(f"--parallel-eyes is not available for `vgrasp render {args.source}`")
    target, sink_path, out = _output(args)
    overlays = None if args.no_overlays else OverlayOptions(ghost=not args.no_ghost)
    if args.source == "shoot":
        from ..render.movie import default_every
        from ..render.shoot import render_shoot

        scfg = _shoot_config(args)
        every = args.every or default_every(scfg.rate_hz)
        fps = scfg.rate_hz / every
    else:
        from ..render.grasps import render_grasps
        from ..render.movie import default_every
        from ..validate.physics_truth import TruthProtocol

        protocol = TruthProtocol()
        every = args.every or default_every(1.0 / protocol.timestep_s)  # physics steps per picture
        fps = 1.0 / (protocol.timestep_s * every)
    try:
        sink = open_sink(sink_path, fps)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    unit = "operations" if args.source == "shoot" else "candidates"
    with progress(f"render {args.source}", enabled=not args.json, unit=unit) as update, sink:
        try:
            if args.source == "shoot":
                r = render_shoot(sink, scfg, subject=args.subject, mode=args.mode, every=every, stereo=args.stereo,
                                 stereo_config=cfg, overlays=overlays, max_frames=args.max_frames, observer=progress_observer(update))
            else:
                r = render_grasps(sink, args.object, indices=args.candidates, seed=args.seed, hand=args.hand,
                                  friction=args.physics_friction, every=every, stereo=args.stereo, config=cfg,
                                  overlays=overlays is not None, max_frames=args.max_frames, observer=progress_observer(update))
        except ValueError as exc:
            raise InputError(str(exc)) from None
    target.commit()
    _renderer_note(args, r)
    r = {"source": args.source, "out": str(out), "format": "video" if out.suffix.lower() in VIDEO_SUFFIXES else "png",
         **r}
    if args.json:
        print_json(r)
        return 0
    print(f"vgrasp render {args.source}: {r['rendered']} {'stereo' if r['stereo'] else 'mono'} pictures "
          f"({r['size'][0]}×{r['size'][1]}), every {r['every']} → {r['video_fps']} fps video" if r["size"] else
          f"vgrasp render {args.source}: no pictures")
    print(f"renderer {r['renderer']}: {r['render_fps']} pictures/s while rendering ({r['render_s']} s)")
    if args.source == "shoot":
        for s in r["shots"]:
            print(f"  operation {s['index']}: ring {s['ring']:2d}  time {s['time_s']:6.2f} s  "
                  f"grasp {'-' if s['grasp_s'] is None else format(s['grasp_s'], '.2f') + ' s'}")
        if not r["complete"]:
            print(f"  stopped after {r['rendered']} pictures (--max-frames)")
    else:
        for c in r["candidates"]:
            if not c["found"]:
                print(f"  candidate {c['index']}: none (no attempt touched the object)")
                continue
            t = c["truth"]
            verdict = "stable" if t["stable"] else f"failed in {t['failed_phase']}" + (", dropped" if t["dropped"] else "")
            print(f"  candidate {c['index']} ({c['source']}): {verdict}; fingers {', '.join(t['fingers']) or '-'}; "
                  f"max slip {t['max_displacement_m'] * 1000:.1f} mm")
    print(f"written: {r['out']}")
    return 0


def _fov_curve(args) -> int:
    from ..bench.fov_curve import fov_curve, plot_fov_curve

    png = policy.out_file(args.out, suffixes=(".png",))
    with progress("fov curve", enabled=not args.json) as update:
        rows = fov_curve(seconds=args.seconds, on_point=update)
    plot_fov_curve(rows, png.partial)
    png.commit()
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
