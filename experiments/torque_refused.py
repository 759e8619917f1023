"""Which held grasps the torque rule refuses, and how much they turned in the ground truth.

    python experiments/torque_refused.py RUN_DIR [--physics-mu material|0.3|0.6|1.0]

RUN_DIR is a ``vgrasp sweep --out`` folder (its ``candidates.jsonl``). Among the candidates the
shipped default accepts and the truth holds, it splits those the default + torque rule
(``GraspConfig(torque=True)``) keeps from those it refuses, and prints per side how many, the
truth's largest turn and displacement (medians), per object how many are refused, what touched
(palm, fingers, pads) and the rule's torque over its capacity (docs/tuning.md, "The torque rule
against both truths").
"""
from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from run_records import friction_label, judged, missing, object_coms, read_records
from vgrasp.config import GraspConfig
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import ObjectProps, evaluate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--physics-mu", default="material", help="the truth's μ label (default: the material's)")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "torque_refused"):
        return 2
    label = friction_label(a.physics_mu)
    recs = judged(read_records(a.run_dir), label)
    coms = object_coms(r["object"] for r in recs)
    base, torque = GraspConfig(), GraspConfig(torque=True)
    kept, refused = [], []
    for r in recs:
        t = r["truth"][label]
        fc = finger_contacts_from_dict(r["contacts"])
        obj = ObjectProps(r["mass"], friction=t["friction"], material=r["material"], com=coms[r["object"]])
        if not (t["stable"] and evaluate(fc, obj, base).grasped):
            continue
        e = evaluate(fc, obj, torque)
        (kept if e.grasped else refused).append((r, t, e.torque))
    for name, rows in (("kept", kept), ("refused", refused)):
        if not rows:
            print(f"{name}: 0")
            continue
        turn = np.array([t["max_rotation_deg"] for _, t, _ in rows])
        moved = np.array([t["max_displacement_m"] * 1000 for _, t, _ in rows])
        print(f"{name}: {len(rows)}, turned {np.median(turn):.1f}° (median; quartiles {np.percentile(turn, 25):.1f}–"
              f"{np.percentile(turn, 75):.1f}), moved {np.median(moved):.1f} mm (median)")
    print("refused per object:", dict(Counter(r["object"] for r, _, _ in refused)))
    print("refused (palm contact, fingers touching, pads):",
          dict(Counter((t["palm_contact"], len(t["fingers"]), len(t.get("pad_fingers", []))) for _, t, _ in refused)))
    ratios = [tr.torque_nm / tr.resist_nm for _, _, tr in refused if tr.resist_nm]
    if ratios:
        print(f"refused: the rule's torque / capacity {np.median(ratios):.2f} (median)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
