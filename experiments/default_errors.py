"""The shipped default's false positives and false negatives against a sweep's ground truth, by cause.

    python experiments/default_errors.py RUN_DIR [--physics-mu material|0.3|0.6|1.0] [--rows]

RUN_DIR is a ``vgrasp sweep --out`` folder (its ``candidates.jsonl``). For every candidate the
default (``GraspConfig()``) gets wrong at the chosen physics μ it measures what could explain it
(docs/tuning.md, "Where the default is wrong"):

* the centre of mass's distance from the widest opposed pair's contact axis (the pinch axis), mm;
* the fingers the rules count (the synthesis contacts) against the pads the truth presses, and the
  counted fingers that only rest (touching, no pad: the truth pushes them with nothing);
* the Rule 3 friction-cone sum over the weight with the rules' forces (``finger_force`` where the
  contacts' force is unknown) and with the truth's (5 N on the counted fingers the truth has a pad
  on, 0 on the others);
* the truth's outcome: the phase it failed in, turned (max rotation ≥ ``TURN_DEG``) or slid;
  whether the palm touched;
* for false negatives, the rule that refused;
* the squeeze's balance: with every pressing finger at exactly ``finger_force`` along its inward
  normal (the truth's premise: each pad presses 5 N, whatever the others do), the resultant
  R = m·g + Σ f_i·n_in,i must be carried by friction alone, Σ μ·f_i·sin∠(n_i, R) ≥ |R|
  (:func:`squeeze_balance`); ``--balance`` prints the default's F1 with and without it.

Prints a per-object table and, with ``--rows``, one line per wrong candidate.
"""
from __future__ import annotations

import argparse
import math
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from run_records import friction_label, judged, missing, object_coms, read_records
from vgrasp.config import GraspConfig
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import ObjectProps, evaluate
from vgrasp.rules.scalar import anti_disturbance, disturbance_force, widest_pair
from vgrasp.validate.metrics import agreement

#: A fall whose largest rotation relative to the hand is at least this (degrees) counts as "turned",
#: below it as "slid": the 5° split of docs/physics_truth.md's mug count ("11 turn by less than 5°").
TURN_DEG = 5.0


def axis_offset_mm(points, normals, com) -> float | None:
    """Distance (mm) of ``com`` from the line through the widest opposed pair's contact points."""
    pair = widest_pair(normals)
    if pair is None:
        return None
    a, b = np.asarray(points[pair[0]]), np.asarray(points[pair[1]])
    u = b - a
    ln = float(np.linalg.norm(u))
    if ln < 1e-9:
        return None
    u /= ln
    r = np.asarray(com) - a
    return float(np.linalg.norm(r - (r @ u) * u)) * 1000


def squeeze_balance(normals, forces, friction: float, weight_vec) -> tuple[bool, float]:
    """(passes, |R| N): can the contacts' friction carry the resultant R = F_e + Σ f_i·n_in,i of
    fixed normal forces ``forces`` (outward ``normals``) and the load ``weight_vec``? Each contact's
    friction lies in its tangent plane, so along R it gives at most μ·f_i·sin∠(n_i, R)."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    f = np.asarray(forces, dtype=float).reshape(-1)
    r = np.asarray(weight_vec, dtype=float) - (f[:, None] * n).sum(axis=0)
    mag = float(np.linalg.norm(r))
    if mag < 1e-9:
        return True, 0.0
    d = r / mag
    carry = float(sum(friction * fi * np.linalg.norm(np.cross(d, ni)) for fi, ni in zip(f, n)))
    return carry >= mag, mag


def classify(run_dir: Path, label: str = "material", cfg: GraspConfig | None = None) -> list[dict]:
    """One row per candidate (every candidate with contacts and a truth at ``label``)."""
    cfg = cfg or GraspConfig()
    recs = judged(read_records(run_dir), label)
    coms = object_coms(r["object"] for r in recs)
    rows = []
    for r in recs:
        t = r["truth"][label]
        fc = finger_contacts_from_dict(r["contacts"])
        codes, points, normals, _ = fc.as_lists
        names = list(r["contacts"]["fingers"])
        obj = ObjectProps(r["mass"], friction=t["friction"], material=r["material"], com=coms[r["object"]])
        e = evaluate(fc, obj, cfg)
        fe = disturbance_force(r["mass"], cfg)
        weight = math.sqrt(sum(v * v for v in fe))
        pads = set(t.get("pad_fingers") or ())
        mu = t["friction"]
        fs = [cfg.finger_force if v != v else v for v in fc.as_lists[3]]
        rules_sum = anti_disturbance(normals, fs, mu, fe).resist_n if names else 0.0
        pad_sum = anti_disturbance(normals, [cfg.finger_force if n in pads else 0.0 for n in names], mu,
                                   fe).resist_n if names else 0.0
        balanced, residual = squeeze_balance(normals, fs, mu, fe) if names else (False, 0.0)
        refused = None
        if not e.grasped:
            refused = ("rule1" if not e.rule1.passed else "rule2" if not e.rule2.passed else "rule3")
        rows.append({
            "object": r["object"], "index": r["index"], "source": (r.get("candidate") or {}).get("source"),
            "accepted": bool(e.grasped), "stable": bool(t["stable"]),
            "offset_mm": axis_offset_mm(points, normals, coms[r["object"]]) if len(names) >= 2 else None,
            "counted": names, "pads": sorted(pads, key=["thumb", "index", "middle", "ring", "pinky"].index),
            "resting": [n for n in names if n not in pads],
            "pads_not_counted": [n for n in pads if n not in names],
            "rules_margin": rules_sum / weight, "pad_margin": pad_sum / weight,
            "palm": bool(t["palm_contact"]), "phase": t["failed_phase"],
            "turned_deg": t["max_rotation_deg"], "moved_mm": t["max_displacement_m"] * 1000,
            "refused": refused, "balanced": balanced, "squeeze_residual_n": residual,
            "weight_n": weight,
            "widest_deg": None if e.rule2.passed is None else e.rule2.widest_angle_deg,
            "theta_crit_deg": e.rule2.coulomb_angle_deg,
        })
    return rows


def _q(v) -> str:
    v = [x for x in v if x is not None]
    if not v:
        return "—"
    return f"{np.median(v):.0f} ({np.percentile(v, 25):.0f}–{np.percentile(v, 75):.0f})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--physics-mu", default="material", help="the truth's μ label (default: the material's)")
    ap.add_argument("--rows", action="store_true", help="one line per wrong candidate")
    ap.add_argument("--balance", action="store_true", help="the default's F1 with and without the squeeze balance")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "default_errors"):
        return 2
    label = friction_label(a.physics_mu)
    rows = classify(a.run_dir, label)
    tp = sum(r["accepted"] and r["stable"] for r in rows)
    fp = [r for r in rows if r["accepted"] and not r["stable"]]
    fn = [r for r in rows if not r["accepted"] and r["stable"]]
    print(f"{len(rows)} candidates, {sum(r['stable'] for r in rows)} stable; TP {tp}, FP {len(fp)}, FN {len(fn)}")
    for name, group in (("false positives", fp), ("false negatives", fn)):
        print(f"\n{name}: {len(group)}; per object {dict(Counter(r['object'] for r in group))}")
        by = defaultdict(list)
        for r in group:
            by[r["object"]].append(r)
        for obj, rs in sorted(by.items(), key=lambda kv: -len(kv[1])):
            turned = sum(r["turned_deg"] >= TURN_DEG for r in rs if r["phase"])
            print(f"  {obj:14s} n {len(rs):2d}  offset mm {_q([r['offset_mm'] for r in rs]):14s} "
                  f"counted/pads {_q([len(r['counted']) for r in rs])}/{_q([len(r['pads']) for r in rs])}  "
                  f"with resting {sum(bool(r['resting']) for r in rs):2d}  "
                  f"rules margin {np.median([r['rules_margin'] for r in rs]):.2f}  "
                  f"pad margin {np.median([r['pad_margin'] for r in rs]):.2f} (<1: {sum(r['pad_margin'] < 1 for r in rs)})  "
                  f"unbalanced {sum(not r['balanced'] for r in rs)}  "
                  f"palm {sum(r['palm'] for r in rs)}  turned/slid {turned}/{sum(bool(r['phase']) for r in rs) - turned}  "
                  f"phases {dict(Counter(r['phase'] for r in rs if r['phase']))}  "
                  f"refused {dict(Counter(r['refused'] for r in rs if r['refused']))}")
        if a.rows:
            for r in group:
                print(f"    {r['object']}#{r['index']} {r['source']} counted {r['counted']} pads {r['pads']} "
                      f"palm {r['palm']} offset {r['offset_mm'] if r['offset_mm'] is None else round(r['offset_mm'], 1)} "
                      f"margin {r['rules_margin']:.2f}/{r['pad_margin']:.2f} "
                      f"squeeze residual {r['squeeze_residual_n']:.1f} N{'' if r['balanced'] else ' (unbalanced)'} {r['phase']} "
                      f"turned {r['turned_deg']:.1f} moved {r['moved_mm']:.1f} refused {r['refused']} "
                      f"widest {r['widest_deg'] if r['widest_deg'] is None else round(r['widest_deg'])} "
                      f"crit {r['theta_crit_deg'] if r['theta_crit_deg'] is None else round(r['theta_crit_deg'])}")
    if a.balance:
        for name, pred in (("default", [r["accepted"] for r in rows]),
                           ("default + squeeze balance", [r["accepted"] and r["balanced"] for r in rows])):
            m = agreement(np.array(pred, dtype=bool), np.array([r["stable"] for r in rows], dtype=bool))
            print(f"\n{name}: F1 {float(m.f1[0]):.3f} (P {float(m.precision[0]):.2f} / R {float(m.recall[0]):.2f}), "
                  f"{int(m.tp[0] + m.fp[0])} accepted")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
