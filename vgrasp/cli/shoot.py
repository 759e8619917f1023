"""``vgrasp shoot``: virtual shooting trials (seed 001 §7) — simulated subjects × modes × operations."""
from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

from ..errors import InputError
from ._common import print_json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "shoot", help="run virtual shooting trials (gesture vs handle), seed 001 §7",
        description="Simulated operators shoot at the 10-ring target through the Baxter arm. Default: the "
                    "seed 001 protocol (15 subjects, both modes, 10 operations each). One task = one subject x "
                    "mode, stored in DIR/results.sqlite; re-running the same command resumes.")
    p.add_argument("config", nargs="?", help="shooting config TOML (default: the built-in seed 001 protocol)")
    p.add_argument("--mode", choices=("gesture", "handle", "both"), default=None)
    p.add_argument("--subjects", type=int, default=None)
    p.add_argument("--shots", type=int, default=None, help="operations per subject and mode")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--grasp", choices=("engine", "none"), default=None,
                   help="gesture mode: 'engine' = the grasp engine must attach the gun first (the protocol); "
                        "'none' = start with the gun in the nominal grip (aim only)")
    p.add_argument("--workers", type=int, default=None, help="local processes (0 = in-process)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument("--out", default="shoot-out", help="output folder (default ./shoot-out)")
    p.add_argument("--fresh", action="store_true", help="discard a previous run in --out")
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


def run(args) -> int:
    from ..runner import RunStore, Task, make_executor, progress_bar, run_tasks
    from ..tasks.shooting_report import summarise, write_outputs
    from ..tasks.shooting import run_trial_task

    cfg = _config(args)
    out = Path(args.out)
    tasks = [Task(f"{mode}/{s:03d}", run_trial_task, (cfg.to_dict(), s, mode))
             for mode in cfg.modes for s in range(cfg.subjects)]
    t0 = time.perf_counter()
    with RunStore.open(out, cfg.to_dict(), command=sys.argv, fresh=args.fresh) as store, \
            make_executor(args.workers, args.scheduler) as executor, \
            progress_bar("shoot", enabled=not args.json) as update:
        run_tasks(store, tasks, executor, progress=update)
        results = store.results()
    wall = time.perf_counter() - t0
    summary = summarise(results)
    write_outputs(out, results, summary)
    sim = sum(r["sim_time_s"] for r in results)
    trial_wall = sum(r["wall_s"] for r in results)
    rtf = sim / trial_wall if trial_wall > 0 else 0.0
    if args.json:
        print_json({"out": str(out), "modes": summary["modes"], "realtime_factor": rtf,
                    "wall_s": wall})
    else:
        for mode, m in summary["modes"].items():
            print(f"{mode:8s} shots {m['shots']:4d}  mean time {m['mean_time_s']:6.2f} s  "
                  f"mean ring {m['mean_ring']:5.2f}")
        print(f"outputs in {out}  (realtime factor {rtf:.1f}x)")
    return 0
