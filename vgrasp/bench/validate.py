"""Benchmarks of the physics ground truth and of sweep verdicts on real mesh candidates (``vgrasp bench``)."""
from __future__ import annotations

import time

import numpy as np

from ..config import GraspConfig
from ..rules import CandidateBatch, ObjectProps, SettingsGrid, evaluate, evaluate_settings
from ..units import GRAVITY
from ..validate.physics_truth import TruthProtocol
from ..validate.pipeline import Pipeline

BENCH_OBJECTS = ("sphere", "pepper_shaker")
BENCH_CANDIDATES = 12


def bench_physics_truth(objects=BENCH_OBJECTS, n: int = BENCH_CANDIDATES, protocol: TruthProtocol | None = None) -> dict:
    """Physics ground truth per candidate (key ``physics_truth_per_s``, target ≥ 5 per core).

    Same-run baseline ``raw_steps_per_s`` / ``raw_truth_per_s``: ``stepSimulation`` alone in the same
    scene for as many steps as the protocol ran per candidate on average (what the protocol costs
    without world rebuilding, checks and driving). ``truth_visuals_off_ratio``: the same candidates,
    each run also with the hand's visual shapes loaded (``TruthWorld.hand_visuals = True``, as
    before they were left out of unobserved runs), interleaved candidate by candidate so that both
    see the same machine load: time with visuals / time without.
    """
    pipe = Pipeline(protocol=protocol)
    try:
        work = []
        for name in objects:
            obj = pipe.object(name)
            work += [(obj, c) for c in obj.generator.candidates(n)]
        world = pipe.world
        dt = dt_visual = 0.0
        steps = 0
        for obj, c in work:
            for visual in (True, None):
                world.hand_visuals = visual
                t0 = time.perf_counter()
                res = world.run(obj.spec, c, obj.spec.material.friction, obj.generator.synergy)
                if visual is None:
                    dt += time.perf_counter() - t0
                    steps += res.steps
                else:
                    dt_visual += time.perf_counter() - t0
        mean_steps = steps / len(work)
        step = world.sim.client.stepSimulation
        k = int(round(mean_steps)) * 10
        t0 = time.perf_counter()
        for _ in range(k):
            step()
        raw = (time.perf_counter() - t0) / k
    finally:
        pipe.close()
    return {"physics_truth_per_s": len(work) / dt, "physics_truth_ms": dt / len(work) * 1e3,
            "truth_mean_steps": mean_steps, "raw_steps_per_s": 1.0 / raw, "raw_truth_per_s": 1.0 / (raw * mean_steps),
            "truth_visual_hand_per_s": len(work) / dt_visual, "truth_visuals_off_ratio": dt_visual / dt,
            "truth_candidates": len(work), "solver_iterations": pipe.protocol.solver_iterations}


def bench_sweep_verdicts(candidates: int = 1000, settings: int = 1000, seed: int = 0) -> dict:
    """Verdicts of real mesh candidates × settings (key ``settings_verdicts_per_s``; target 1,000 ×
    1,000 in ≤ 2 s). Candidates: the contacts of sphere and pepper-shaker candidates, repeated to
    ``candidates``. Same-run baseline ``scalar_verdicts_per_s``: :func:`evaluate` one by one."""
    pipe = Pipeline()
    fcs, masses = [], []
    for name in BENCH_OBJECTS:
        obj = pipe.object(name)
        for c in obj.generator.candidates(20):
            fcs.append(obj.generator.contacts.finger_contacts(c.angles, c.palm_position, c.palm2world))
            masses.append(obj.mass)
    idx = np.arange(candidates) % len(fcs)
    cands = [fcs[i] for i in idx]
    dist = np.array([[0.0, 0.0, -masses[i] * GRAVITY] for i in idx])
    rng = np.random.default_rng(seed)
    grid = SettingsGrid(rng.uniform(30, 170, settings), rng.random(settings) < 0.5, rng.uniform(0.1, 1.2, settings),
                        rng.uniform(1, 10, settings))
    t0 = time.perf_counter()
    evaluate_settings(CandidateBatch.from_finger_contacts(cands, dist), grid)
    dt = time.perf_counter() - t0
    k = 2000
    t0 = time.perf_counter()
    for i in range(k):
        s = grid.setting(i % settings)
        cfg = GraspConfig(angle_deg=s["angle_deg"], pairing=s["pairing"], finger_force=s["finger_force"],
                          angle_mode=s["angle_mode"])
        evaluate(cands[i % candidates], ObjectProps(float(masses[idx[i % candidates]]), s["friction"]), cfg,
                 disturbance=dist[i % candidates])
    ds = (time.perf_counter() - t0) / k
    return {"settings_verdicts_per_s": candidates * settings / dt, "settings_verdicts_s": dt,
            "scalar_verdicts_per_s": 1.0 / ds}


__all__ = ["bench_physics_truth", "bench_sweep_verdicts"]
