"""The grasp study on meshes the project does not ship, as a new user would run it.

    python experiments/unshipped_meshes.py [MESH ...] [--n 60] [--config NAME|TOML] [--squeeze N] [--json]

Runs ``vgrasp grasps MESH --n N --json`` (the default rules and truth, seed 0) on each mesh, by
default the pybullet_data objects vgrasp names (duck, teddy, bunny), pybullet's own mug
(``objects/mug``) and the first five ``random_urdfs``. Prints, per mesh, its material and mass,
accepted / stable / F1, force_closure_stable / force_closure, and whether
the project's targets hold (F1 ≥ 0.7 with ≥ 6 accepted and ≥ 6 stable; a force-closure ratio ≥ 0.5;
docs/physics_truth.md, "Meshes the project does not ship").
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

MESHES = ("duck", "teddy", "bunny", "objects/mug", "random_urdfs/000", "random_urdfs/001", "random_urdfs/002",
          "random_urdfs/003", "random_urdfs/004")
#: The targets (docs/physics_truth.md).
MIN_F1, MIN_COUNT, MIN_FC_RATIO = 0.7, 6, 0.5


def run(mesh: str, n: int, config: str | None, squeeze: float | None = None) -> dict:
    cmd = [sys.executable, "-m", "vgrasp", "grasps", mesh, "--n", str(n), "--json"]
    if config:
        cmd += ["--config", config]
    if squeeze is not None:
        cmd += ["--squeeze", repr(squeeze)]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        return {"object": mesh, "error": (out.stderr.strip().splitlines() or ["failed"])[-1]}
    d = json.loads(out.stdout)
    d["seconds"] = round(time.perf_counter() - t0, 1)
    return d


def verdicts(d: dict) -> dict:
    fc = d["force_closure"]
    ratio = d["force_closure_stable"] / fc if fc else None
    return {"f1_target": d["f1"] >= MIN_F1 and d["accepted"] >= MIN_COUNT and d["stable"] >= MIN_COUNT,
            "fc_ratio": ratio, "fc_target": ratio is not None and ratio >= MIN_FC_RATIO}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("meshes", nargs="*", default=list(MESHES))
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--config", help="a GraspConfig preset or TOML (default: the shipped default)")
    ap.add_argument("--squeeze", type=float, help="the physics pads' force, N (default: the rules' finger force)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    for m in a.meshes:
        d = run(m, a.n, a.config, a.squeeze)
        if "error" not in d:
            d.update(verdicts(d))
        rows.append(d)
        print(f"{m}: done", file=sys.stderr)
    if a.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'mesh':18s} {'material':12s} {'g':>5s} {'acc':>4s} {'stable':>6s} {'F1':>5s} {'fc':>7s} targets")
    for d in rows:
        if "error" in d:
            print(f"{d['object']:18s} error: {d['error']}")
            continue
        fc = f"{d['force_closure_stable']}/{d['force_closure']}"
        t = ("F1 ok" if d["f1_target"] else "F1 no") + ", " + ("fc ok" if d["fc_target"] else "fc no")
        print(f"{d['object']:18s} {d['material']:12s} {d['mass_kg'] * 1000:5.0f} {d['accepted']:4d} {d['stable']:6d} "
              f"{d['f1']:5.2f} {fc:>7s} {t}")
    ok = [d for d in rows if "error" not in d]
    print(f"F1 target met on {sum(d['f1_target'] for d in ok)} of {len(ok)}, "
          f"force-closure ratio on {sum(d['fc_target'] for d in ok)} of {len(ok)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
