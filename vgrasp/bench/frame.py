"""The frame-pipeline benchmark of ``vgrasp bench``: what the Python layer costs on top of the physics,
measured in one run.

The frame pipeline: a tracking frame arrives as protocol-v6 JSON text (what the live service
sends), is decoded (orjson, as :mod:`vgrasp.leap.live` does), parsed and validated, filtered,
retargeted, drives the physics hand, the physics
advances the frame's substeps, the hand's health is checked, and the grasp engine runs (FSM,
contact read-out, rules, attach/release). The baseline is ``stepSimulation`` alone on the same
world with the same substeps: a second world built identically runs the same pipeline, frame for
frame, outside the timed region — its hand driven to the same targets, its health check, and its
grasp engine, so it holds the ball with the same attach constraint over the same frames — and only its
physics steps are timed. ``ratio = frame_us / raw_step_us``. (A baseline without the engine would time
a world in which the ball is never attached: while the pipeline holds it, the attach constraint and
the hand's contacts with the ball make each step dearer, and that physics would be counted as the
Python layer's; the two worlds' engine events are compared, and differing ones fail the benchmark.)
Setting up the session (building the hand body from the first frame: URDF load, constraint,
motors) is outside the timed region in both: it happens once per session or hand id, not per frame.

The motion is the scripted reach–grasp–lift–open of :mod:`vgrasp.operators.scripted` over a table
with a ball (the demo scene), so contacts and the grip are part of the cost.
"""
from __future__ import annotations

import json
import time

import orjson

import numpy as np

from ..engine import GraspEngine
from ..filters import FilterConfig, FrameFilter
from ..hand import default_hand
from ..leap.protocol import frame_to_v6, parse_v6_frame
from ..leap.stream import StreamValidator
from ..operators.scripted import ReachGrasp, reach_grasp_frames
from ..rules import ObjectProps
from ..sim.world import Sim, SimConfig
from ..sim.demo_scene import BALL_FRICTION, BALL_MASS, demo_scene
from ..tracking import HandTracker

#: The tracking rate the real-time factor refers to (a Leap Motion's usual rate).
TRACKING_HZ = 110.0
#: Each measurement is repeated and the fastest repeat is reported: the minimum is the least
#: disturbed by whatever else the machine runs.
REPEATS = 5
#: Times are this process's CPU time ("on one core"): another process competing for the cores
#: then delays the benchmark without inflating its figures. Resolution is nanoseconds on Linux.
_clock = time.process_time


def _frames_json(n_cycles: int = 1) -> list[str]:
    model = default_hand("right")
    sc = ReachGrasp(rate_hz=TRACKING_HZ)
    texts = []
    for k in range(n_cycles):
        for fr in reach_grasp_frames(model, sc, t0=k * (sc.duration_s + 1.0 / TRACKING_HZ)):
            texts.append(json.dumps(frame_to_v6(fr)))
    return texts


def bench_frame() -> dict:
    """Time the whole per-frame pipeline (grasp engine included) against ``stepSimulation`` alone.

    Returns
    -------
    dict with ``frame_us``, ``raw_step_us``, ``ratio``, ``realtime_factor`` (at 110 Hz tracking),
    ``steps_per_frame``, ``frames``, ``python_us`` (frame_us − raw_step_us: what the Python layer
    adds), ``raw_step_no_engine_us`` (the steps of a world whose hand is only driven, never holding
    the ball: what ``raw_step_us`` was before the baseline ran the engine) and ``accelerated`` (always False: everything runs as Python; the key stays for readers of
    older results, which had an optional compiled fast path).
    """
    texts = _frames_json()
    model = default_hand("right")
    cfg = SimConfig()

    def pipeline() -> tuple[float, int, list]:
        with Sim(cfg) as sim:
            scene = demo_scene(sim)
            tracker = HandTracker(sim, lambda h: model, sides=("right",))
            engine = GraspEngine(tracker)
            engine.register_object(scene["ball"], ObjectProps(mass=BALL_MASS, friction=BALL_FRICTION))
            stream = StreamValidator()
            flt = FrameFilter(FilterConfig())
            steps = []
            # session set-up, not per-frame work: the hand body (URDF load, constraint, motors) is
            # built from the first frame before the clock starts, as in the baseline below
            first = parse_v6_frame(orjson.loads(texts[0]))[0]
            for hand in first.hands:
                tracker.body_for(hand)
            t0 = _clock()
            for text in texts:
                frame = stream.accept(orjson.loads(text), parse_v6_frame)
                if frame is None:
                    steps.append(0)
                    continue
                frame = flt.apply(frame)
                if frame is None:
                    steps.append(0)
                    continue
                steps.append(tracker.step(frame))
                engine.step(frame)  # FSM, contact read-out, rules, attach/release
            return _clock() - t0, len(texts), steps, [(e.frame, e.kind) for e in engine.events]

    def raw(steps_per_frame: list, events: list | None) -> float:
        """Seconds of physics steps in the pipeline's world (``events``: the engine's, which the world
        must reproduce), or, with ``events=None``, in a world whose hand is only driven."""
        with Sim(cfg) as sim:
            scene = demo_scene(sim)
            tracker = HandTracker(sim, lambda h: model, sides=("right",))
            engine = GraspEngine(tracker)
            engine.register_object(scene["ball"], ObjectProps(mass=BALL_MASS, friction=BALL_FRICTION))
            stream = StreamValidator()
            flt = FrameFilter(FilterConfig())
            total = 0.0
            for text, n in zip(texts, steps_per_frame):
                frame = stream.accept(orjson.loads(text), parse_v6_frame)
                frame = None if frame is None else flt.apply(frame)
                if frame is None:
                    continue
                # everything but the physics outside the timed region, as HandTracker.step does it
                # (the first frame also builds the body)
                for hand in frame.hands:
                    body = tracker.body_for(hand)
                    body.drive(hand.palm_position, hand.palm2world, body.model.retarget(hand), palm_quat=hand.palm_quat)
                t = _clock()
                sim.step(n)
                total += _clock() - t
                if events is not None:
                    for body in tracker.bodies.values():
                        fault = body.check()
                        if fault is not None:
                            body.recover(fault)
                    engine.step(frame)
            got = [(e.frame, e.kind) for e in engine.events]
            if events is not None and got != events:
                raise RuntimeError(f"the baseline world's engine events {got} differ from the pipeline's {events}")
            return total

    best_pipe, best_raw, best_bare, steps = np.inf, np.inf, np.inf, None
    for _ in range(REPEATS):
        t_pipe, n, steps, events = pipeline()
        best_pipe = min(best_pipe, t_pipe)
        best_raw = min(best_raw, raw(steps, events))
        best_bare = min(best_bare, raw(steps, None))
    frame_us = best_pipe / n * 1e6
    raw_us = best_raw / n * 1e6
    return {
        "frame_us": round(frame_us, 2),
        "raw_step_us": round(raw_us, 2),
        "ratio": round(frame_us / raw_us, 4),
        "realtime_factor": round((1e6 / TRACKING_HZ) / frame_us, 3),
        "python_us": round(frame_us - raw_us, 2),
        "raw_step_no_engine_us": round(best_bare / n * 1e6, 2),
        "accelerated": False,
        "steps_per_frame": round(float(np.mean(steps)), 4),
        "frames": n,
        "solver_iterations": cfg.solver_iterations,
        "physics_timestep_s": cfg.timestep_s,
    }
