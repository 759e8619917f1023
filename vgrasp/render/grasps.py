"""Render the physics ground truth of grasp candidates: the hand closing, the support removed, the shakes.

Candidates come from :class:`~vgrasp.geometry.candidates.CandidateGenerator` and run through the ground
truth exactly as ``vgrasp grasps`` runs them (:class:`vgrasp.validate.pipeline.Pipeline`, i.e.
:meth:`vgrasp.validate.physics_truth.TruthWorld.run`, unchanged). Pictures are taken per physics step:
:meth:`vgrasp.sim.world.Sim.observe` hands every physics step of the run to a
:class:`GraspObserver` (the one observer protocol, :mod:`vgrasp.observe`). The observer only reads the world (poses, contact points) and renders, so the run's
:class:`~vgrasp.validate.physics_truth.TruthResult` equals an unobserved run's (tested).

Phases are labelled from the protocol's step counts (close, settle, hold, shake-x/y/z, then the drop
check after a failure); the failure is found by the protocol's own criterion (the object's position
relative to the palm further than ``tolerance_m`` from its reference, or its rotation beyond
``rotation_limit_deg``), measured in the observer; the label's failed phase is checked against the
result's (``phase_labels_agree``).

Overlays: per finger the contact position (red dot) and the object's outward normal (green arrow), the
object's displacement from its reference in the palm frame, the finger forces, phase, step and time.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..contacts import contacts_from_pybullet
from ..observe import Observer, Tick, notify
from ..units import FINGERS
from .movie import default_every
from .overlay import draw_contact_arrows, text_scale
from .snapshot import Camera, draw_text
from .stereo import (
    StereoConfig,
    eye_cameras,
    render_camera,
    select_renderer,
    side_by_side,
)

#: Camera elevation above the horizontal (deg) and framing: the object's bounding radius plus a hand's
#: reach (m: fingers are ~0.1 m long), times a margin — the whole hand and the object stay in view.
GRASP_VIEW_ELEVATION_DEG = 25.0
HAND_REACH_M = 0.1
GRASP_FRAME_MARGIN = 1.2


def grasp_camera(candidate, origin, radius_m: float, width: int, height: int, fov_deg: float) -> Camera:
    """A camera on the object (at ``origin``) from the side, perpendicular to the palm's approach.

    The view direction is horizontal-perpendicular to the palm → object line (so the fingers' closing is
    seen side-on, not hidden behind the back of the hand), raised by :data:`GRASP_VIEW_ELEVATION_DEG`.
    """
    origin = np.asarray(origin, float)
    approach = -np.asarray(candidate.palm_position, float)  # palm → object (object frame = world axes)
    side = np.cross(approach, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6 * max(1e-9, np.linalg.norm(approach)):
        side = np.array([1.0, 0.0, 0.0])  # approach from above/below: view along x
    side /= np.linalg.norm(side)
    el = math.radians(GRASP_VIEW_ELEVATION_DEG)
    d = math.cos(el) * side + math.sin(el) * np.array([0.0, 0.0, 1.0])
    r = (radius_m + HAND_REACH_M) * GRASP_FRAME_MARGIN
    dist = r / math.sin(math.radians(min(fov_deg, fov_deg * width / height)) / 2)
    eye = origin + dist * d
    return Camera(eye=tuple(eye.tolist()), target=tuple(origin.tolist()), fov_deg=fov_deg, width=width,
                  height=height, near=0.01, far=max(5.0, 2 * dist))


#: What each protocol phase is, for the pictures (the names are TruthResult.failed_phase's).
PHASE_TEXT = {"close": "close: fingers squeeze, the object on its support",
              "settle": "support removed: settle (gravity compensated)",
              "hold": "hold: gravity only",
              "shake-x": "shake along x (+a, -a, +a)", "shake-y": "shake along y (+a, -a, +a)",
              "shake-z": "shake along z (+a, -a, +a)"}


def _phases(protocol) -> list[tuple[str, int]]:
    """(phase, last step number) of an uninterrupted run, in order (phase names as the protocol's)."""
    p = protocol
    out, n = [], 0
    for name, k in ([("close", p.steps(p.close_s)), ("settle", p.steps(p.settle_s)), ("hold", p.steps(p.hold_s))]
                    + [(f"shake-{a}", p.steps(1.0 / p.shake_hz)) for a in p.axes]):
        n += k
        out.append((name, n))
    return out


class GraspObserver:
    """The per-step observer of one candidate's truth run: phase tracking, pictures to a sink."""

    def __init__(self, world, sink, candidate, label: str, *, every: int, stereo: bool, config: StereoConfig,
                 overlays: bool, radius_m: float, max_frames: int | None = None):
        from ..validate.physics_truth import OBJECT_POSITION

        self.world, self.sink, self.candidate, self.label = world, sink, candidate, label
        self.every, self.stereo, self.cfg, self.overlays = int(every), bool(stereo), config, bool(overlays)
        self.max_frames = max_frames
        self.protocol = world.protocol
        self.phases = _phases(self.protocol)
        self.n_close = self.phases[0][1]
        self.n_settle = self.phases[1][1]
        w, h = config.eye_size
        self.camera = grasp_camera(candidate, OBJECT_POSITION, radius_m, w, h, config.eye_fov_deg)
        self.ref = None
        self.failed: str | None = None
        self.max_d = 0.0
        self.render_s = 0.0
        self.stopped = False
        self.n = 0

    # -- what the protocol measures -------------------------------------------------------------------
    def _relative(self):
        c = self.world.sim.client
        pp, pq = c.getBasePositionAndOrientation(self.world.hand.body)
        op, oq = c.getBasePositionAndOrientation(self.world.body.body_id)
        ip, iq = c.invertTransform(pp, pq)
        return c.multiplyTransforms(ip, iq, op, oq)

    def phase(self, n: int) -> str:
        if self.failed is not None:
            return f"failed in {self.failed}: drop check"
        for name, last in self.phases:
            if n <= last:
                return name
        return "done"

    def __call__(self, tick: Tick) -> None:
        self.n += 1  # steps of this candidate's run (the sim counts every run's)
        n = self.n
        if self.stopped:
            return
        d = None
        if n == self.n_settle:
            self.ref = self._relative()
        elif self.ref is not None and self.failed is None:
            rp, rq = self._relative()
            d = math.dist(rp, self.ref[0])
            dq = abs(sum(a * b for a, b in zip(rq, self.ref[1])))
            rot = math.degrees(2.0 * math.acos(min(1.0, dq)))
            self.max_d = max(self.max_d, d)
            lim = self.protocol.rotation_limit_deg
            if d > self.protocol.tolerance_m or (lim is not None and rot > lim):
                self.failed = self.phase(n)
        if n % self.every and n != self.n_close:
            return
        t0 = time.perf_counter()
        self.sink.write(self.picture(n))
        self.render_s += time.perf_counter() - t0
        if self.max_frames is not None and self.sink.frames >= self.max_frames:
            self.stopped = True

    # -- one picture -----------------------------------------------------------------------------------
    def picture(self, n: int) -> np.ndarray:
        sim = self.world.sim
        c = sim.client
        hand, obj = self.world.hand, self.world.body.body_id
        fc = contacts_from_pybullet(c.getContactPoints(bodyA=hand.body, bodyB=obj), obj, hand.link_map, hand.body)
        ph = self.phase(n)
        lines = [f"{self.label}  step {n}  t = {n * self.protocol.timestep_s:6.3f} s", PHASE_TEXT.get(ph, ph)]
        if self.ref is not None:
            rp, _ = self._relative()
            lines.append(f"object moved {1000 * math.dist(rp, self.ref[0]):6.2f} mm in the palm frame "
                         f"(limit {1000 * self.protocol.tolerance_m:g} mm)")
        if len(fc):
            lines.append("contacts: " + ", ".join(f"{FINGERS[f]} {force:.1f} N"
                                                  for f, force in zip(fc.fingers.tolist(), fc.forces.tolist())))
        else:
            lines.append("contacts: none")
        cams = eye_cameras(self.camera, self.cfg) if self.stereo else (self.camera,)
        imgs = []
        for cam in cams:
            img = render_camera(sim, cam, self.cfg)
            if self.overlays:
                if len(fc):
                    img = draw_contact_arrows(img, c, cam, fc.points, fc.normals)
                img = draw_text(img, lines, scale=text_scale(img))
            imgs.append(img)
        return side_by_side(*imgs) if self.stereo else imgs[0]


def render_grasps(sink, object_name: str, *, indices=(0,), seed: int = 0, hand: str = "right",
                  friction: float | None = None, every: int | None = None, stereo: bool = False,
                  config: StereoConfig | None = None, overlays: bool = True, max_frames: int | None = None,
                  observer: Observer | None = None, pipeline=None) -> dict:
    """Run candidates ``indices`` of ``object_name`` through the physics ground truth, writing pictures.

    Parameters
    ----------
    sink : VideoSink or PngSink
    object_name : anything :func:`vgrasp.objects.resolve_object` accepts
    indices : candidate indices (an index without a candidate is reported and skipped)
    seed, hand : the candidate generator's seed and hand (as ``vgrasp grasps``)
    friction : μ in physics (default: the object's material μ)
    every : physics steps per picture (default :func:`default_every`: real time at 30 fps)
    stereo, config, overlays : as :func:`vgrasp.render.movie.render_run`
    max_frames : stop writing after this many pictures (the runs still finish: their results are exact)
    observer : :class:`~vgrasp.observe.Observer`, called with ``Tick(kind="candidate")`` after each candidate
    pipeline : a :class:`~vgrasp.validate.pipeline.Pipeline` to use (default: a new one, closed at the end)

    Returns
    -------
    dict : ``object``, ``seed``, ``friction``, ``candidates``: per index ``{index, found, source, truth
        (TruthResult dict), phase_labels_agree, pictures}``, ``rendered``, ``every``, ``video_fps``,
        ``stereo``, ``eye`` [w, h], ``size``, ``renderer``, ``render_s``, ``render_fps``.
    """
    from ..validate.pipeline import Pipeline

    cfg = config or StereoConfig()
    own = pipeline is None
    pipe = pipeline or Pipeline(hand, seed=seed)
    try:
        obj = pipe.object(object_name)
        mu = obj.physics_friction("material") if friction is None else float(friction)
        if not (math.isfinite(mu) and mu >= 0):
            raise ValueError(f"friction must be a finite number >= 0, got {friction}")
        world = pipe.world
        k = default_every(1.0 / world.protocol.timestep_s) if every is None else int(every)  # steps per picture
        if k < 1:
            raise ValueError(f"every must be ≥ 1, got {every}")
        lo, hi = obj.geometry.bounds
        radius = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)) / 2)
        out, render_s = [], 0.0
        indices = list(indices)
        for j, i in enumerate(indices):
            cand = obj.generator.candidate(int(i))
            rec = {"index": int(i), "found": cand is not None}
            if cand is not None:
                label = f"{object_name} candidate {i} ({cand.source}), mu {mu:g}"
                obs = GraspObserver(world, sink, cand, label, every=k, stereo=stereo, config=cfg,
                                    overlays=overlays, radius_m=radius, max_frames=max_frames)
                before = sink.frames
                with world.sim.observe(obs):
                    res = world.run(obj.spec, cand, mu, obj.generator.synergy)
                render_s += obs.render_s
                rec.update(source=cand.source, truth=res.to_dict(), phase_labels_agree=obs.failed == res.failed_phase,
                           pictures=sink.frames - before)
            out.append(rec)
            notify(observer, j + 1, len(indices), "candidate")
        w, h = cfg.eye_size
        return {"object": object_name, "seed": seed, "friction": mu, "candidates": out,
                "rendered": int(sink.frames), "every": k,
                "video_fps": round(1.0 / (world.protocol.timestep_s * k), 4), "stereo": bool(stereo),
                "eye": [w, h], "size": list(sink.size) if sink.size else None,
                "renderer": select_renderer(world.sim, cfg.renderer).name, "render_s": round(render_s, 3),
                "render_fps": round(sink.frames / render_s, 3) if render_s > 0 else None}
    finally:
        if own:
            pipe.close()
