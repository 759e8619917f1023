"""``vgrasp sweep CONFIG.toml``: score grasp-rule settings against physics over objects × candidates."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from . import policy
from ._common import print_json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="sweep rule thresholds (θ, pairing, μ, finger force) against a physics ground truth",
        description="Run a threshold sweep (a TOML config, e.g. experiments/sweeps/smoke.toml): grasp candidates on "
        "the configured objects, their geometry-only contacts, a physics ground truth per candidate, physics μ and pad squeeze (physics_friction, physics_squeeze), "
        "then the verdicts of every rule setting scored against physics (precision, recall, F1, accuracy per "
        "material), the recommended setting per material and plots. Results go to an SQLite store in --out, one "
        "row per finished task: re-running the same command after an interruption (even kill -9) resumes. "
        "--status DIR says how far a run got. See docs/tuning.md.",
    )
    p.add_argument("config", nargs="?", metavar="CONFIG.toml", type=policy.input_file, help="the sweep configuration")
    p.add_argument("--out", metavar="DIR", help="output folder (default: sweeps/<config name>); re-running the same "
                   "command resumes its run there; any other non-empty folder is refused unless --fresh")
    p.add_argument("--workers", type=policy.count(0), metavar="N",
                   help="local worker processes (spawn; default: the CPUs available; 0 = in-process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed cluster at tcp://HOST:PORT")
    p.add_argument("--status", metavar="DIR", help="print how far the run in DIR got, and exit")
    p.add_argument("--fresh", action="store_true", help="clear --out first (a previous run or other files)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"out", "tasks": {"total", "done"}, "best": {MATERIAL: {...}}, "pooled": '
                   '{...}, "default": {GROUP: {"f1", "precision", "recall", "accuracy", ...}}}; "default" holds the shipped '
                   'default configuration\'s metrics for every group of "best" and "pooled"')
    p.set_defaults(func=run)


def run(args) -> int:
    from ..runner import make_executor, read_status

    if args.status:
        st = read_status(args.status)
        if args.json:
            print_json({"out": str(args.status), "tasks": {"total": st["total"], "done": st["done"]}, "status": st})
        else:
            print(f"{args.status}: {st['done']}/{st['total']} tasks done ({st['percent']:.1f} %), "
                  f"{st['failed']} failed, last session {st['state']}, "
                  f"{'running now' if st['active'] else 'not running'}; updated {st['updated_at']}")
        return 0
    if not args.config:
        raise InputError("give CONFIG.toml (or --status DIR)")
    from ..runner import progress_bar
    from ..sweep import best_json, default_json, load_sweep_config, pooled_json, run_sweep

    cfg = load_sweep_config(args.config)  # every value, name and path resolved before anything runs
    out = Path(args.out) if args.out else Path("sweeps") / cfg.name
    target = policy.out_dir(out, "sweep", fresh=args.fresh, resumable=True)
    with make_executor(args.workers, args.scheduler) as executor, \
            progress_bar(f"sweep {cfg.name}", enabled=not args.json) as update:
        res = run_sweep(cfg, out, executor, progress=update, fresh=args.fresh, command=sys.argv,
                        plots=not args.no_plots, analysis_dir=target.stage)
    target.commit()
    best = best_json(res.analysis) if res.analysis else {}
    if args.json:
        print_json({"out": str(out), "tasks": {"total": res.total, "done": res.done}, "best": best,
                    "computed": res.computed, "elapsed_s": round(res.elapsed_s, 3), "executor": res.executor,
                    "candidates": res.analysis["candidates"] if res.analysis else None,
                    "pooled": pooled_json(res.analysis) if res.analysis else {},
                    "default": default_json(res.analysis) if res.analysis else {}})
        return 0
    print(f"sweep {cfg.name}: {res.done}/{res.total} tasks ({res.computed} computed now, {res.elapsed_s:.1f} s, "
          f"{res.executor}) -> {out}")
    if res.analysis:
        print(f"{res.analysis['candidates']} candidates x {res.analysis['settings']} settings; best per group "
              f"(highest F1, then accuracy, then grid order — the star of the F1 plots):")
        for g, b in best.items():
            print(_best_line(g, b))
        pooled = pooled_json(res.analysis)
        if pooled:
            print("pooled (every material together, per physics mu: more stable examples, the more reliable view):")
            for g, b in pooled.items():
                print(_best_line(g, b))
        for g, d in default_json(res.analysis).items():
            print(f"  shipped default (GraspConfig()) on {g}: F1 {d['f1']:.2f}, precision {d['precision']:.2f}, "
                  f"recall {d['recall']:.2f}, accuracy {d['accuracy']:.2f}, {d['accepted']} accepted")
    return 0


def _best_line(group: str, b: dict) -> str:
    from ..sweep import torque_label

    mu = "mixed (each material's own)" if b["physical_friction"] is None else f"{b['physical_friction']:g}"
    why = ""
    if not b["supported"]:
        why = (" -- no stable candidate: not a recommendation" if not b["stable"] else
               " -- the best accepts nothing: not a recommendation")
    mode = (f" ({b['angle_mode']})" if b.get("angle_mode", "fixed") != "fixed" else "") + torque_label(b)
    return (f"  {group:>16}: theta {b['angle_deg']:g} deg{mode}, {b['pairing']}, rule mu {b['friction']:g} "
            f"(physics mu {mu}), {b['finger_force']:g} N: F1 {b['f1']:.3f} P {b['precision']:.3f} "
            f"R {b['recall']:.3f} acc {b['accuracy']:.3f} ({b['stable']}/{b['candidates']} stable){why}")
