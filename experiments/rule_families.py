"""Rule families judged against a sweep's physics ground truth, candidate by candidate.

    python experiments/rule_families.py RUN_DIR [--loads gravity|protocol] [--json]

RUN_DIR is a ``vgrasp sweep --out`` folder (its ``candidates.jsonl``: per candidate the geometry
contacts and the physics outcome at every physics μ). Each family is a :class:`~vgrasp.config.GraspConfig`
judged by the library's own :func:`~vgrasp.rules.evaluate` (the scalar path, so the wrench LP is
included, which the sweep's vectorised grid cannot run), each candidate at the physics μ of its
group, its object's centre of mass given. Prints precision, recall and F1 per physics-μ group
(docs/tuning.md, "Rule families against the pad truth").
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from run_records import judged, missing, object_coms, read_records
from vgrasp.sweep import POOLED, group_name
from vgrasp.config import TORQUE_SWING_M, GraspConfig, preset
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import ObjectProps, evaluate
from vgrasp.units import GRAVITY
from vgrasp.validate.metrics import agreement
from vgrasp.validate.physics_truth import TruthProtocol

#: The families compared: the seed's literal rules; the opposition pairing at 90° and 80° in the
#: fixed and the coulomb mode (the shipped default: 80°, coulomb) and with θ_crit(μ) on every finger;
#: the wrench LP with point contacts and with soft fingers of torsion γ 2, 5 and 10 mm ("pad-truth"
#: is the preset of that name: θ 60° coulomb, γ 5 mm); the scalar torque rule on the default and at
#: 70° and 60°, and with the swing allowance of the truth's tolerance (``torque_swing_m``).
FAMILIES: dict[str, GraspConfig] = {
    "seed001 (all-pairs 90°, fixed)": preset("seed001"),
    "opposition 90°, fixed": GraspConfig(angle_deg=90.0, angle_mode="fixed"),
    "opposition 90°, coulomb": GraspConfig(angle_deg=90.0),
    "opposition 80°, fixed": GraspConfig(angle_mode="fixed"),
    "default (opposition 80°, coulomb)": GraspConfig(),
    "opposition, θ_crit(μ) (friction)": GraspConfig(angle_mode="friction"),
    "opposition 60° fixed + wrench (point)": GraspConfig(angle_deg=60.0, angle_mode="fixed", wrench=True),
    "opposition 60° coulomb + wrench (soft, 2 mm)": preset("pad-truth").override(wrench_torsion_m=0.002),
    "pad-truth (60° coulomb + wrench, soft 5 mm)": preset("pad-truth"),
    "opposition 60° coulomb + wrench (soft, 10 mm)": preset("pad-truth").override(wrench_torsion_m=0.01),
    "default + wrench (soft, 5 mm)": GraspConfig(wrench=True, wrench_torsion_m=0.005),
    # the scalar torque rule (docs/rules.md, "The torque rule"): pad torsion (2/3)·μ·f·a about the
    # widest pair's contact axis plus the other fingers' friction-cone lever arms
    "default + torque (a 5 mm)": GraspConfig(torque=True),
    "default + torque (a 10 mm)": GraspConfig(torque=True, torque_pad_radius_m=0.01),
    "opposition 70° coulomb + torque (a 5 mm)": GraspConfig(angle_deg=70.0, torque=True),
    "opposition 60° coulomb + torque (a 5 mm)": GraspConfig(angle_deg=60.0, torque=True),
    # the torque judged after the object may swing its centre of mass by the truth's 1 cm tolerance
    "default + torque (a 5 mm, swing 1 cm)": GraspConfig(torque=True, torque_swing_m=TORQUE_SWING_M),
    "opposition 70° coulomb + torque (a 5 mm, swing 1 cm)": GraspConfig(angle_deg=70.0, torque=True,
                                                                      torque_swing_m=TORQUE_SWING_M),
}


def protocol_loads(mass: float, protocol: TruthProtocol) -> list[tuple[float, float, float]]:
    """The disturbances the ground truth applies (docs/physics_truth.md): gravity in the hold, then
    gravity plus the inertial force ∓m·a of each shake's peak acceleration ±a along each axis."""
    g = (0.0, 0.0, -mass * GRAVITY)
    out = [g]
    for axis in range(3):
        for sign in (1.0, -1.0):
            d = list(g)
            d[axis] -= sign * mass * protocol.shake_accel
            out.append((d[0], d[1], d[2]))
    return out


def _metrics(pred: list[bool], truth: list[bool]) -> dict:
    a = agreement(np.array(pred, dtype=bool), np.array(truth, dtype=bool))
    return {"f1": float(a.f1[0]), "precision": float(a.precision[0]), "recall": float(a.recall[0]),
            "accepted": int(a.tp[0] + a.fp[0]), "stable": int(a.tp[0] + a.fn[0]), "candidates": len(pred)}


def families(run_dir: Path, loads: str = "gravity") -> dict:
    """Every family on every candidate of ``run_dir``; ``loads`` = ``"gravity"`` (the rules' default
    disturbance, m·g) or ``"protocol"`` (a grasp must resist every load of :func:`protocol_loads`)."""
    recs = judged(read_records(run_dir))
    coms = object_coms(r["object"] for r in recs)
    labels = sorted({k for r in recs for k in r["truth"]}, key=lambda k: (k != "material", k))
    protocol = TruthProtocol()
    out: dict = {"run": str(run_dir), "candidates": len(recs), "loads": loads, "families": {}}
    for fam, cfg in FAMILIES.items():
        t0 = time.perf_counter()
        groups = {}
        for label in labels:
            pred, truth = [], []
            for r in recs:
                t = r["truth"][label]
                fc = finger_contacts_from_dict(r["contacts"])
                obj = ObjectProps(r["mass"], friction=t["friction"], material=r["material"], com=coms[r["object"]])
                if loads == "protocol":
                    ok = all(evaluate(fc, obj, cfg, disturbance=d).grasped for d in protocol_loads(r["mass"], protocol))
                else:
                    ok = evaluate(fc, obj, cfg).grasped
                pred.append(bool(ok))
                truth.append(bool(t["stable"]))
            groups[group_name(POOLED, label)] = _metrics(pred, truth)
        out["families"][fam] = {"config": {k: v for k, v in cfg.to_dict().items() if k != "materials"},
                                "groups": groups, "seconds": time.perf_counter() - t0}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, help="a `vgrasp sweep --out` folder (its candidates.jsonl)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--loads", choices=("gravity", "protocol"), default="gravity",
                    help="the disturbance judged: m·g (the rules' default) or every load the ground truth applies")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "rule_families"):
        return 2
    res = families(a.run_dir, a.loads)
    if a.json:
        print(json.dumps(res, indent=1))
        return 0
    groups = list(next(iter(res["families"].values()))["groups"])
    print(f"{res['candidates']} candidates of {res['run']}, loads: {res['loads']}; "
          "F1 (precision / recall) per physics-μ group")
    print(f"{'family':40s} " + " ".join(f"{g:>18s}" for g in groups))
    for fam, v in res["families"].items():
        cells = [f"{m['f1']:.2f} ({m['precision']:.2f}/{m['recall']:.2f})" for m in v["groups"].values()]
        print(f"{fam:40s} " + " ".join(f"{c:>18s}" for c in cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
