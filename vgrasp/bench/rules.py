"""Timings of the grasp rules, each against a baseline measured in the same run (``vgrasp bench``)."""
from __future__ import annotations

import gc
import math
import time

import numpy as np

from ..config import GraspConfig
from ..contacts import ContactSet, FingerContacts, aggregate_by_finger
from ..units import FINGERS, GRAVITY
from ..rules.batch import CandidateBatch, SettingsGrid, evaluate_settings
from ..rules.records import ObjectProps
from ..rules.scalar import disturbance_force, evaluate


def _bench_case() -> tuple[FingerContacts, ObjectProps]:
    """A fixed 5-finger grasp of a 4 cm-radius sphere (thumb opposing four fingers), 0.2 kg."""
    r = 0.04
    az = np.radians([180.0, -30.0, -10.0, 10.0, 30.0])
    el = np.radians([0.0, 10.0, 0.0, -10.0, -20.0])
    n = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    return FingerContacts.from_fingers(FINGERS, r * n, n, [6.0, 3.0, 3.0, 2.0, 1.5]), ObjectProps(0.2, 0.6)


def bench_rules(n: int = 10_000, repeats: int = 3) -> dict[str, float]:
    """Time :func:`evaluate` on a fixed 5-finger case (key ``rules_us``, µs per evaluation).

    Each evaluation gets a fresh :class:`FingerContacts` (so the list conversion is included).
    Baselines measured in the same run: ``rules_numpy_us`` — the same verdicts through the numpy
    path (:func:`evaluate_settings` with one candidate and one setting); ``aggregate_us`` — building
    the per-finger aggregate from 10 raw points (2 per finger). Best of ``repeats``; the garbage
    collector is paused while ``rules_us`` is timed (as :mod:`timeit` does).
    """
    fc, obj = _bench_case()
    cfg = GraspConfig(pairing="opposition")
    best = math.inf
    gc_was_on = gc.isenabled()
    gc.disable()  # as timeit does: the collector's pauses depend on what else lives in the process
    try:
        for _ in range(repeats):
            sets = [FingerContacts(fc.fingers, fc.points, fc.normals, fc.forces) for _ in range(n)]
            t0 = time.perf_counter()
            for s in sets:
                evaluate(s, obj, cfg)
            best = min(best, (time.perf_counter() - t0) / n)
    finally:
        if gc_was_on:
            gc.enable()
    m = max(1, n // 10)
    fe = disturbance_force(obj.mass, cfg)
    grid = SettingsGrid([cfg.angle_deg], [True], [obj.friction], [cfg.finger_force])
    best_np = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(m):
            evaluate_settings(CandidateBatch.from_finger_contacts([fc], fe), grid, cfg.collinear_area)
        best_np = min(best_np, (time.perf_counter() - t0) / m)
    raw = ContactSet(
        points=np.repeat(fc.points, 2, axis=0) + np.tile([[0.001, 0, 0], [-0.001, 0, 0]], (5, 1)),
        normals=np.repeat(fc.normals, 2, axis=0),
        forces=np.repeat(fc.forces / 2, 2),
        elements=np.repeat(np.arange(5), 2),
    )
    best_agg = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(m):
            aggregate_by_finger(raw)
        best_agg = min(best_agg, (time.perf_counter() - t0) / m)
    return {
        "rules_us": best * 1e6,
        "rules_numpy_us": best_np * 1e6,
        "rules_speedup_vs_numpy": best_np / best,
        "aggregate_us": best_agg * 1e6,
    }


def bench_settings_verdicts(candidates: int = 1000, settings: int = 1000, seed: int = 0) -> dict[str, float]:
    """Time :func:`evaluate_settings` on random candidates × settings (key ``settings_verdicts_per_s``).

    Baseline in the same run: ``scalar_verdicts_per_s`` — :func:`evaluate` one by one on a sample.
    """
    rng = np.random.default_rng(seed)
    cands = [_random_fc(rng) for _ in range(candidates)]
    fe = (0.0, 0.0, -0.2 * GRAVITY)
    batch = CandidateBatch.from_finger_contacts(cands, fe)
    grid = SettingsGrid(
        rng.uniform(30, 170, settings), rng.random(settings) < 0.5, rng.uniform(0.1, 1.2, settings),
        rng.uniform(1, 10, settings),
    )
    t0 = time.perf_counter()
    evaluate_settings(batch, grid)
    dt = time.perf_counter() - t0
    k = 2000
    t0 = time.perf_counter()
    for i in range(k):
        st = grid.setting(i % len(grid))
        cfg = GraspConfig(angle_deg=st["angle_deg"], pairing=st["pairing"], finger_force=st["finger_force"],
                          angle_mode=st["angle_mode"])
        evaluate(cands[i % len(cands)], ObjectProps(0.2, st["friction"]), cfg, disturbance=fe)
    ds = (time.perf_counter() - t0) / k
    return {
        "settings_verdicts_per_s": candidates * settings / dt,
        "settings_verdicts_s": dt,
        "scalar_verdicts_per_s": 1.0 / ds,
    }


def _random_fc(rng: np.random.Generator) -> FingerContacts:
    """A random aggregated contact set (1–5 fingers, random unit normals, points within 5 cm)."""
    k = int(rng.integers(1, 6))
    fingers = sorted(rng.choice(5, size=k, replace=False).tolist())
    n = rng.normal(size=(k, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    p = rng.uniform(-0.05, 0.05, size=(k, 3))
    f = np.where(rng.random(k) < 0.3, np.nan, rng.uniform(0, 8, k))
    return FingerContacts(np.asarray(fingers), p, n, f)
