"""What touches the object while the ground truth holds it: per link, the measured forces, phase by phase.

    python experiments/hold_contacts.py RUN_DIR OBJECT INDEX [OBJECT INDEX ...] [--physics-mu material|0.3|0.6|1.0]

RUN_DIR is a ``vgrasp sweep --out`` folder; each named candidate (its ``candidates.jsonl`` record) is
run again with the run's own :class:`~vgrasp.validate.TruthProtocol` (its store's manifest, so point pads
for a ``study_pads.toml`` run; the default without a store) at that physics μ, an observer
reading ``getContactPoints`` every step. Per phase (close with the support, settle, hold, each shake)
it prints, averaged over the phase's steps (the hold: its last 0.05 s before a failure, else its
end): per link (``finger:bone``, ``:pad`` for the force-controlled pads) the normal force, the
tangential friction force and the deepest penetration; and the sums μ·ΣN over pads and over the
other links against the weight (docs/tuning.md, "Where the default is wrong").
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from run_records import friction_label, judged, missing, read_records
from vgrasp.geometry.candidates import GraspCandidate
from vgrasp.hand import default_hand
from vgrasp.objects.library import resolve_object
from vgrasp.errors import InputError
from vgrasp.runner.store import RunStore
from vgrasp.units import GRAVITY
from vgrasp.validate import TruthProtocol, TruthWorld

#: The steps averaged at the end of the hold (s): the pads' force average of the truth is 0.02 s;
#: a longer window smooths the solver's step-to-step jitter on the rigid links.
WINDOW_S = 0.05


def run_protocol(run_dir: Path) -> TruthProtocol:
    """The truth protocol the run's candidates were judged with (``protocol`` of its store's manifest), or the
    default when the folder has no results store."""
    try:
        with RunStore.open_existing(run_dir) as store:
            return TruthProtocol(**store.manifest["protocol"])
    except InputError:
        return TruthProtocol()


def link_name(hand, link: int) -> str:
    if link in hand.pad_joints:
        return f"{hand.link_map.get(link, ('?', None))[0]}:pad"
    finger, bone = hand.link_map.get(link, ("palm" if link == -1 else "?", None))
    return finger if bone is None else f"{finger}:{bone}"


def run(world: TruthWorld, spec, cand: GraspCandidate, mu: float) -> tuple[dict, object]:
    p = world.protocol
    bounds = [("close", p.steps(p.close_s)), ("settle", p.steps(p.settle_s)), ("hold", p.steps(p.hold_s))]
    bounds += [(f"shake-{a}", p.steps(1.0 / p.shake_hz)) for a in p.axes]
    edges, k = [], 0
    for name, n in bounds:
        edges.append((name, k, k + n))
        k += n
    per_step: list[dict] = []

    def observer(_tick):
        hand, body = world.hand, world.body
        c = world.sim.client
        rec = defaultdict(lambda: [0.0, 0.0, 0.0])
        for cp in c.getContactPoints(bodyA=hand.body, bodyB=body.body_id):
            name = link_name(hand, cp[3])
            r = rec[name]
            r[0] += cp[9]
            r[1] += float(np.hypot(cp[10], cp[12]))
            r[2] = min(r[2], cp[8])
        pos, _ = c.getBasePositionAndOrientation(body.body_id)
        per_step.append({"links": dict(rec), "pos": pos})

    with world.sim.observe(observer):
        res = world.run(spec, cand, mu)
    phases = {}
    for name, a, b in edges:
        steps = per_step[a:min(b, len(per_step))]
        if not steps:
            break
        if name == "hold":
            w = p.steps(WINDOW_S)
            steps = steps[-w:]
        links = sorted({k for s in steps for k in s["links"]})
        phases[name] = {ln: tuple(float(np.mean([s["links"].get(ln, (0.0, 0.0, 0.0))[i] for s in steps]))
                                  for i in range(3)) for ln in links}
    return phases, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("pairs", nargs="*", help="OBJECT INDEX pairs")
    ap.add_argument("--all", action="store_true",
                    help="every candidate: one JSON line each (the hold's forces on pads and on other links)")
    ap.add_argument("--physics-mu", default="material")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "hold_contacts"):
        return 2
    if len(a.pairs) % 2:
        ap.error("give OBJECT INDEX pairs")
    label = friction_label(a.physics_mu)
    recs = {(r["object"], r["index"]): r for r in read_records(a.run_dir)}
    want = [(a.pairs[i], int(a.pairs[i + 1])) for i in range(0, len(a.pairs), 2)]
    if a.all:
        want = [(r["object"], r["index"]) for r in judged(list(recs.values()), label)]
    world = TruthWorld(default_hand("right"), run_protocol(a.run_dir))
    for key in want:
        r = recs[key]
        t = r["truth"][label]
        spec = resolve_object(key[0])
        cand = GraspCandidate.from_dict(r["candidate"])
        phases, res = run(world, spec, cand, t["friction"])
        w = r["mass"] * GRAVITY
        if a.all:
            hold = phases.get("hold", {})
            print(json.dumps({"object": key[0], "index": key[1], "stable": res.stable, "recorded": t["stable"],
                              "weight_n": w, "mu": t["friction"], "failed": res.failed_phase,
                              "pads_n": sum(v[0] for k, v in hold.items() if k.endswith(":pad")),
                              "other_n": sum(v[0] for k, v in hold.items() if not k.endswith(":pad")),
                              "links": {k: round(v[0], 3) for k, v in hold.items()}}), flush=True)
            continue
        print(f"\n{key[0]}#{key[1]} μ {t['friction']} weight {w:.2f} N: stable {res.stable} (recorded {t['stable']}), "
              f"failed {res.failed_phase}, turned {res.max_rotation_deg:.1f}°, moved {res.max_displacement_m * 1000:.1f} mm; "
              f"rules' contacts {r['contacts']['fingers']}, pads {list(res.pad_fingers)}")
        for ph, links in phases.items():
            pads = sum(v[0] for k, v in links.items() if k.endswith(":pad"))
            other = sum(v[0] for k, v in links.items() if not k.endswith(":pad"))
            cells = ", ".join(f"{k} {v[0]:.1f}/{v[1]:.1f} N ({-v[2] * 1000:.2f} mm)" for k, v in links.items() if v[0] > 0.05)
            print(f"  {ph:8s} μΣN pads {t['friction'] * pads:5.2f} N, other links {t['friction'] * other:6.2f} N | {cells}")
    world.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
