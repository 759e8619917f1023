"""How repeatable is the physics ground truth under a sub-millimetre change of the grasp? The ceiling
that gives any rule judged against it.

    python experiments/truth_repeatability.py RUN_DIR [--shift-mm 0.5] [--k 3] [--workers 2] [--out FILE]

RUN_DIR is a ``vgrasp sweep --out`` folder (its ``candidates.jsonl``). Every candidate is run again
in the default :class:`~vgrasp.validate.TruthProtocol` at its material's μ, ``k`` times, each time
with the palm moved by ``shift-mm`` in a seeded random direction (the same hand angles and pads:
the candidate's own pose within the synthesis's 1 mm contact tolerance, docs/tuning.md). A
candidate's *p* is the share of its runs (the sweep's own run and the k shifted ones) that are
stable.

Printed: how many outcomes flip; and the F1 ceiling of a deterministic rule against this truth —
the best any rule can expect when the truth of a candidate is a draw with probability p: predict
stable iff p ≥ 1/2, then E[TP] = Σ p, E[FP] = Σ (1 − p) over the predicted, E[FN] = Σ p over the
rest, F1 = 2 TP / (2 TP + FP + FN). The shipped default's expected F1 against the same draws is
printed beside it (docs/physics_truth.md, "How repeatable the truth is").

``--out FILE`` appends one JSON line per candidate as it finishes and skips the candidates already
in it, so a killed run loses nothing.
"""
from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from run_records import judged, missing, object_coms, read_records
from vgrasp.config import GraspConfig
from vgrasp.geometry.candidates import GraspCandidate
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import ObjectProps, evaluate
from vgrasp.validate.pipeline import MATERIAL, Pipeline

_PIPE: Pipeline | None = None


def _pipeline() -> Pipeline:
    global _PIPE
    if _PIPE is None:
        _PIPE = Pipeline("right")
    return _PIPE


def shifts(index: int, object_name: str, k: int, shift_m: float) -> np.ndarray:
    """(k, 3) palm shifts of length ``shift_m`` in directions seeded by the candidate's object and index."""
    seed = [index, sum(map(ord, object_name))]
    v = np.random.default_rng(seed).normal(size=(k, 3))
    return shift_m * v / np.linalg.norm(v, axis=1, keepdims=True)


def rerun(rec: dict, k: int, shift_m: float) -> dict:
    """The candidate of ``rec`` run ``k`` times with its palm shifted; stable per run."""
    pipe = _pipeline()
    obj = pipe.object(rec["object"])
    cand = GraspCandidate.from_dict(rec["candidate"])
    mu = obj.physics_friction(MATERIAL)
    out = []
    for d in shifts(cand.index, rec["object"], k, shift_m):
        moved = replace(cand, palm_position=cand.palm_position + d)
        out.append(bool(pipe.world.run(obj.spec, moved, mu, obj.generator.synergy).stable))
    return {"object": rec["object"], "index": rec["index"], "stable": bool(rec["truth"][MATERIAL]["stable"]),
            "shifted": out}


def ceiling(p: np.ndarray) -> float:
    """Expected F1 of the rule that predicts stable iff p ≥ 1/2, when each truth is a Bernoulli(p) draw."""
    return expected_f1(p >= 0.5, p)


def expected_f1(pred: np.ndarray, p: np.ndarray) -> float:
    tp, fp, fn = float(p[pred].sum()), float((1 - p[pred]).sum()), float(p[~pred].sum())
    return 2 * tp / (2 * tp + fp + fn) if tp > 0 else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--shift-mm", type=float, default=0.5, help="palm shift per rerun, mm (default 0.5)")
    ap.add_argument("--k", type=int, default=3, help="shifted reruns per candidate (default 3)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, help="JSON lines, appended per candidate; a rerun skips those done")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "truth_repeatability"):
        return 2
    if not (a.k >= 1 and 0 < a.shift_mm <= 5):
        print(f"truth_repeatability: need --k >= 1 and 0 < --shift-mm <= 5, got {a.k}, {a.shift_mm}", file=sys.stderr)
        return 2
    recs = [r for r in judged(read_records(a.run_dir), MATERIAL) if r.get("candidate")]
    done: dict[tuple, dict] = {}
    if a.out and a.out.is_file():
        for line in a.out.open():
            d = json.loads(line)
            done[(d["object"], d["index"])] = d
    todo = [r for r in recs if (r["object"], r["index"]) not in done]
    sink = a.out.open("a") if a.out else None
    shift_m = a.shift_mm / 1000.0
    with ProcessPoolExecutor(max(1, a.workers)) as pool:
        for i, res in enumerate(pool.map(rerun, todo, [a.k] * len(todo), [shift_m] * len(todo), chunksize=4)):
            done[(res["object"], res["index"])] = res
            if sink:
                sink.write(json.dumps(res) + "\n")
                sink.flush()
            print(f"\r{i + 1}/{len(todo)}", end="", file=sys.stderr)
    print(file=sys.stderr)
    rows = [done[(r["object"], r["index"])] for r in recs]
    runs = np.array([[d["stable"], *d["shifted"]] for d in rows], dtype=float)
    p = runs.mean(axis=1)
    flips = int(np.sum((runs[:, 1:] != runs[:, :1])))
    any_flip = int(np.sum(np.any(runs != runs[:, :1], axis=1)))
    pred = []
    coms = object_coms(r["object"] for r in recs)
    for r in recs:
        com = coms[r["object"]]
        obj = ObjectProps(r["mass"], friction=r["truth"][MATERIAL]["friction"], material=r["material"], com=com)
        pred.append(evaluate(finger_contacts_from_dict(r["contacts"]), obj, GraspConfig()).grasped)
    pred = np.array(pred, dtype=bool)
    print(f"{len(rows)} candidates at the materials' μ, {a.k} reruns each with the palm moved {a.shift_mm:g} mm")
    print(f"  stable in the sweep: {int(runs[:, 0].sum())}; reruns that differ from it: {flips} of {runs[:, 1:].size} "
          f"({flips / runs[:, 1:].size:.1%}); candidates with any difference: {any_flip} ({any_flip / len(rows):.1%})")
    print(f"  F1 ceiling of a deterministic rule against these draws: {ceiling(p):.3f}")
    print(f"  the shipped default's expected F1 against them: {expected_f1(pred, p):.3f} "
          f"(against the sweep's run alone: {expected_f1(pred, runs[:, 0]):.3f})")
    per = {}
    for d, row in zip(rows, runs):
        o = per.setdefault(d["object"], [0, 0])
        o[0] += 1
        o[1] += int(np.any(row != row[0]))
    print("  candidates with a difference, per object: " + ", ".join(f"{k} {v[1]}/{v[0]}" for k, v in sorted(per.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
