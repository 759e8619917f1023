"""``vgrasp shoot``: virtual shooting trials (seed 001 §7) — simulated subjects × modes × operations."""
from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

from ..errors import InputError
from ..hand.calibrate import DEFAULT_CALIBRATION_FRAMES, MIN_FRAMES
from . import policy
from ._common import print_json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "shoot", help="run virtual shooting trials (gesture vs handle), seed 001 §7",
        description="Simulated operators shoot at the 10-ring target through the Baxter arm. Default: the "
                    "seed 001 protocol (15 subjects, both modes, 10 operations each). One task = one subject x "
                    "mode, stored in DIR/results.sqlite; re-running the same command resumes.")
    p.add_argument("config", nargs="?", type=policy.input_file, help="shooting config TOML (default: the built-in seed 001 protocol)")
    p.add_argument("--mode", choices=("gesture", "handle", "both"), default=None)
    p.add_argument("--subjects", type=policy.count(1), default=None, help="simulated subjects")
    p.add_argument("--shots", type=policy.count(1), default=None, help="operations per subject and mode")
    policy.add_seed(p, None, "protocol seed (default: the config's)")
    p.add_argument("--grasp", choices=("engine", "none"), default=None,
                   help="gesture mode: 'engine' = the grasp engine must attach the gun first (the protocol); "
                        "'none' = start with the gun in the nominal grip (aim only)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--input", metavar="FILE", default=None, type=policy.input_file,
                     help="gesture mode driven by a recorded hand (any LeapJS / own-format recording, replayed "
                          "in time and looped; one subject). With --grasp none the gun starts in hand, with "
                          "--grasp engine (default) the recorded hand must close on it and the engine decide")
    src.add_argument("--live", metavar="URL", nargs="?", const="ws://127.0.0.1:6437/v6.json", default=None,
                     help="gesture mode driven by the live Leap service (WebSocket v6, default "
                          "ws://127.0.0.1:6437/v6.json), in real time; one subject; a live session cannot resume, "
                          "so an --out holding a run needs --fresh. "
                          "The first --calibration-frames frames that show the hand are a warm-up: they calibrate "
                          "the user's hand model (used for every hand id of that side) and are consumed, not "
                          "played into the trials")
    p.add_argument("--hand", choices=("right", "left"), default=None,
                   help="with --input/--live: the hand to follow (default: the side of --hand-model, else the "
                        "stream's first hand)")
    p.add_argument("--connect-timeout", type=policy.number(0, open_min=True), default=10.0, metavar="S",
                   help="with --live: give up (exit 2) when no frame arrives for S seconds (default 10); the "
                        "warm-up also gives up when S seconds of stream show no hand of the followed side")
    p.add_argument("--calibration-frames", type=policy.count(0), default=None, metavar="N",
                   help=f"with --live: frames of the followed hand the warm-up calibrates from (default "
                        f"{DEFAULT_CALIBRATION_FRAMES} = 1 s at 110 Hz; move the hand, open and close it); 0 = no "
                        f"warm-up, the default hand model; otherwise at least {MIN_FRAMES}")
    p.add_argument("--hand-model", metavar="FILE", default=None, type=policy.input_file,
                   help="with --input/--live: use this hand model JSON (as 'vgrasp calibrate REC --out DIR' "
                        "writes) for the followed hand, e.g. calibrated once from a recording of the user: no "
                        "warm-up (--live), no per-hand-id calibration (--input)")
    p.add_argument("--workers", type=policy.count(0), default=None, help="local processes (0 = in-process)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    policy.add_out_dir(p, "shoot-out", "output folder", resumable=True)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _config(args):
    from ..tasks.shooting import ShootingConfig

    try:
        cfg = ShootingConfig.from_toml(args.config) if args.config else ShootingConfig()
        over = {}
        if args.mode:
            over["modes"] = ("gesture", "handle") if args.mode == "both" else (args.mode,)
        for k in ("subjects", "shots", "seed", "grasp"):
            if getattr(args, k) is not None:
                over[k] = getattr(args, k)
        return replace(cfg, **over) if over else cfg
    except (ValueError, TypeError) as exc:
        raise InputError(str(exc)) from None


def _hand_input(args, cfg):
    """The ``--input`` / ``--live`` source and the config it runs with (one subject, gesture mode)."""
    from ..tasks.shooting.hand_input import HandInput, load_hand_model

    if args.mode not in (None, "gesture"):
        raise InputError(f"--input/--live drive the gesture mode only, got --mode {args.mode}")
    if args.subjects not in (None, 1):
        raise InputError(f"--input/--live drive one subject (the recorded or live hand), got --subjects {args.subjects}")
    if args.live is not None and not args.connect_timeout > 0:
        raise InputError(f"--connect-timeout must be > 0 s, got {args.connect_timeout}")
    if args.calibration_frames is not None and args.live is None:
        raise InputError(f"--calibration-frames is for --live (a recording is calibrated per hand id from the "
                         f"whole file), got --calibration-frames {args.calibration_frames} with --input")
    if args.calibration_frames not in (None, 0) and args.hand_model is not None:
        raise InputError(f"--calibration-frames {args.calibration_frames} and --hand-model exclude each other "
                         f"(a given hand model needs no warm-up)")
    kind, source = ("live", args.live) if args.live is not None else ("recording", args.input)
    frames = DEFAULT_CALIBRATION_FRAMES if args.calibration_frames is None else args.calibration_frames
    try:
        spec = HandInput(kind, source, args.hand, connect_timeout_s=args.connect_timeout,
                         calibration_frames=frames, hand_model=args.hand_model)
    except ValueError as exc:
        raise InputError(str(exc).replace("calibration_frames", "--calibration-frames")) from None
    if spec.hand_model is not None:  # a bad file fails before the run store is touched
        load_hand_model(spec.hand_model, spec.side)
    return spec, replace(cfg, subjects=1, modes=("gesture",))


def _calibration_notice(quiet: bool):
    """The live warm-up's prompts, on stderr when it is a terminal (like the progress bars) and not --json:
    an error stays the one line on stderr."""
    if quiet or not sys.stderr.isatty():
        return None

    def notice(phase: str, info: dict) -> None:
        if phase == "start":
            print(f"calibrating the {info['side']} hand from its next {info['frames']} frames: hold it over the "
                  f"device, open and close it", file=sys.stderr)
        elif info["model"] == "calibrated":
            print(f"calibrated: thumb metacarpal m = {info['thumb_metacarpal_mm']:.2f} mm from {info['frames']} "
                  f"frames (hand ids {info['hand_ids']})", file=sys.stderr)
        elif info["model"] == "default":
            print(f"using the default hand model (m = {info['thumb_metacarpal_mm']:.2f} mm): {info['reason']}",
                  file=sys.stderr)

    return notice


def _run_input(args, cfg, spec, out: Path):
    """One task in-process (a live stream cannot be shared or resumed): stored like the runner's."""
    from ..runner import RunStore
    from ..tasks.shooting.hand_input import run_input_trial

    key = f"gesture/{spec.kind}"
    manifest = {**cfg.to_dict(), "input": spec.to_dict()}
    with RunStore.open(out, manifest, command=sys.argv, fresh=args.fresh or spec.kind == "live") as store:
        store.register([key])
        if key in store.done_keys():
            return store.results()
        t0 = time.time()
        result = run_input_trial(cfg, spec, on_calibration=_calibration_notice(args.json))
        store.put(key, result, started_at=t0)
        return store.results()


def run(args) -> int:
    from ..runner import RunStore, Task, make_executor, progress_bar, run_tasks
    from ..tasks.shooting import run_trial_task

    cfg = _config(args)
    out = Path(args.out)
    target = policy.out_dir(out, "shoot", fresh=args.fresh, resumable=True)  # checked before any trial
    if args.live is not None and not args.fresh and (out / policy.RUN_STORE_FILES[0]).exists():
        raise InputError(f"{out}: holds a run, and a live session cannot resume or share it; use --fresh to "
                         f"replace it or choose another --out")
    if args.input is not None or args.live is not None:
        spec, cfg = _hand_input(args, cfg)
    elif args.hand_model is not None or args.calibration_frames is not None:
        raise InputError("--hand-model and --calibration-frames need --input FILE or --live [URL] "
                         "(the simulated operators have no tracked hand)")
    if args.input is not None or args.live is not None:
        t0 = time.perf_counter()
        results = _run_input(args, cfg, spec, out)
        return _report(args, target, results, time.perf_counter() - t0)
    tasks = [Task(f"{mode}/{s:03d}", run_trial_task, (cfg.to_dict(), s, mode))
             for mode in cfg.modes for s in range(cfg.subjects)]
    t0 = time.perf_counter()
    with RunStore.open(out, cfg.to_dict(), command=sys.argv, fresh=args.fresh) as store, \
            make_executor(args.workers, args.scheduler) as executor, \
            progress_bar("shoot", enabled=not args.json) as update:
        run_tasks(store, tasks, executor, progress=update)
        results = store.results()
    return _report(args, target, results, time.perf_counter() - t0)


#: How the human report names a calibration's ``model``.
_MODEL_WORDS = {"calibrated": "calibrated from the live warm-up", "default": "the default hand",
                "file": "from --hand-model", "per_hand_id": "calibrated per hand id from the recording"}


def _report(args, target, results, wall: float) -> int:
    """Tables and figures staged, then moved into place with the run (so an interrupt while they are
    written leaves none half-written), then the report."""
    from ..tasks.shooting.report import summarise, write_outputs

    out = target.path
    summary = summarise(results)
    write_outputs(target.stage, results, summary)
    target.commit()
    sim = sum(r["sim_time_s"] for r in results)
    trial_wall = sum(r["wall_s"] for r in results)
    rtf = sim / trial_wall if trial_wall > 0 else 0.0
    inputs = [r["input"] for r in results if "input" in r]
    if args.json:
        doc = {"out": str(out), "modes": summary["modes"], "realtime_factor": rtf, "wall_s": wall}
        if inputs:
            doc["input"] = inputs[0]
            doc["shots"] = [{k: s.get(k) for k in ("index", "time_s", "ring", "hit_x", "hit_y", "grasp_s", "fired")}
                            for r in results for s in r["shots"]]
        print_json(doc)
    else:
        for mode, m in summary["modes"].items():
            print(f"{mode:8s} shots {m['shots']:4d}  mean time {m['mean_time_s']:6.2f} s  "
                  f"mean ring {m['mean_ring']:5.2f}")
        for info in inputs:
            ops = [s for r in results for s in r["shots"]]
            grasped = sum(s["grasp_s"] is not None for s in ops)
            fired = sum(bool(s.get("fired")) for s in ops)
            print(f"input {info['kind']} {info['source']} ({info['side']} hand): gun held in {grasped}/{len(ops)} "
                  f"operations, fired in {fired}/{len(ops)} (no shot = ring 0 at max_operation_s)")
            cal = info.get("calibration")
            if cal:
                print(f"hand model: {_MODEL_WORDS.get(cal['model'], cal['model'])}, thumb metacarpal m = "
                      f"{cal['thumb_metacarpal_mm']:.2f} mm" + (f" ({cal['reason']})" if cal.get("reason") else ""))
        print(f"outputs in {out}  (realtime factor {rtf:.1f}x)")
    return 0
