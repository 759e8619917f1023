"""Small study: the rules against the motor-squeeze and the pad-squeeze ground truths.

    python experiments/pad_truth_study.py box cylinder sphere --n 40 [--seed 0]

Candidates from :class:`vgrasp.geometry.candidates.CandidateGenerator` (seeded), each object at its
material's μ; the rules judge the geometric contacts with the 5 N premise and the object's weight as
the disturbance. Prints stable shares, F1 / precision / recall per configuration and truth, and the
pads' measured forces (docs/physics_truth.md quotes its output).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from vgrasp.config import GraspConfig, preset
from vgrasp.geometry.candidates import CandidateGenerator
from vgrasp.hand import default_hand
from vgrasp.objects import ObjectGeometry
from vgrasp.objects.library import resolve_object
from vgrasp.rules import ObjectProps, evaluate
from vgrasp.units import GRAVITY
from vgrasp.validate import TruthProtocol, TruthWorld
from vgrasp.validate.metrics import agreement
from vgrasp.validate.physics_truth import PAD_FORCE_TOLERANCE

#: Written when the engine's default was the seed's all-pairs 90° fixed (now the preset ``seed001``);
#: docs/physics_truth.md quotes the first and the third. The shipped default is the fourth.
CONFIGS = {"seed001": preset("seed001"),
           "all-pairs, friction mode": GraspConfig(pairing="all-pairs", angle_mode="friction"),
           "opposition 90°, fixed": GraspConfig(angle_deg=90.0, angle_mode="fixed"),
           "default": GraspConfig()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("objects", nargs="+")
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    model = default_hand("right")
    worlds = {"motors": TruthWorld(model, TruthProtocol(squeeze="motors")),
              "pads": TruthWorld(model, TruthProtocol(squeeze="pads"))}
    rows = []
    for name in args.objects:
        spec = resolve_object(name)
        gen = CandidateGenerator(ObjectGeometry.from_spec(spec), model, seed=args.seed)
        mu = spec.material.friction
        for c in gen.candidates(args.n):
            if c is None:
                continue
            fc = gen.contacts.finger_contacts(c.angles, c.palm_position, c.palm2world)
            row = {"source": c.source}
            for k, w in worlds.items():
                t = time.perf_counter()
                r = w.run(spec, c, mu)
                row[k], row[k + "_s"], row[k + "_pads"] = r.stable, time.perf_counter() - t, r.pad_forces_n
            mass = worlds["pads"].body.mass
            for k, cfg in CONFIGS.items():
                row[k] = bool(evaluate(fc, ObjectProps(mass, friction=mu, material=spec.material.name), cfg,
                                       disturbance=(0.0, 0.0, -mass * GRAVITY)).grasped)
            rows.append(row)
    for subset in ("all", "placed"):
        rs = [r for r in rows if subset == "all" or r["source"] == subset]
        if not rs:
            continue
        print(f"{subset}: {len(rs)} candidates")
        for truth in worlds:
            t = np.array([r[truth] for r in rs])
            parts = [f"  {truth:6} stable {t.mean():.2f} ({np.mean([r[truth + '_s'] for r in rs]) * 1e3:.0f} ms/run)"]
            for k in CONFIGS:
                a = agreement(np.array([r[k] for r in rs]), t)
                parts.append(f"{k}: F1 {a.f1[0]:.2f} P {a.precision[0]:.2f} R {a.recall[0]:.2f}")
            print(" | ".join(parts))
    pads = np.array([f for r in rows for f in r["pads_pads"]])
    if len(pads):
        n = TruthProtocol().squeeze_n
        print(f"pads: {len(pads)}, within ±{PAD_FORCE_TOLERANCE:.0%} of {n:g} N: "
              f"{np.mean(np.abs(pads - n) <= PAD_FORCE_TOLERANCE * n):.2f}, "
              f"median {np.median(pads):.3f} N")


if __name__ == "__main__":
    main()
