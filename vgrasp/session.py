"""A session: tracked frames drive the physics hands among a scene's objects, and the engine judges them.

One definition of the frame loop, shared by ``vgrasp replay`` (a recording, with or without a scene) and
``vgrasp live`` (the live Leap service, :func:`run_live`). :class:`Session` owns the :class:`~vgrasp.sim.world.Sim`, loads
the scene (:func:`vgrasp.sim.scene.load_scene_into`), the :class:`~vgrasp.tracking.HandTracker` and the
:class:`~vgrasp.engine.GraspEngine` with every movable scene object registered (mass and material from
its spec; fixed objects and the table are scenery). Per frame, :meth:`Session.step`:

1. drives the hands and steps the physics to the frame's time (``HandTracker.step``);
2. runs the engine (``GraspEngine.step``) and returns its events;
3. measures (:meth:`Session.measure`, optional — a live session times 1–2 alone): the kinematic error (FK
   of the retargeted angles vs the recorded joints), the tracking error (simulated vs recorded
   fingertips) split by whether the physics hand touches anything, and the agreement of the engine's
   FSM with the device's own grab/pinch flags;
4. follows every object: how long it was attached, its greatest lift and whether it was dropped.

Object records (``objects`` of the reports): ``attached_s`` = frame time during which a hand held it;
``max_lift_mm`` = the greatest rise of its centre of mass above where it stood at load; ``dropped`` =
after some release it fell more than :data:`DROP_FALL_M` below its height at that release (let go in the
air, or slipped out of the hand).

Live sessions (:func:`run_live`): the live service (:class:`~vgrasp.leap.live.LiveLeap`, validated frames,
reconnects with back-off) → the warm-up calibration of the followed hand (:mod:`vgrasp.hand.warmup`, the
frames consumed) → :class:`Session` with the frame filter replay uses, until ``seconds`` of session time or
a stop request. A silent service, or one without hands, is waited for (``on_notice("waiting", ...)``); a
dropped one is reconnected. With ``record``, the frames that went into the session are written in the
project's format, its metadata carrying the hand models used (:data:`HAND_MODELS_KEY`), and the session
steps each frame as the file's reader will read it back (the reader re-normalises the stored palm vectors,
which can move their last bit), so replaying the file with the same scene gives the same events, bit for bit.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .config import GraspConfig
from .engine import Event, GraspEngine
from .errors import InputError
from .filters import FilterConfig, FrameFilter
from .gestures.grab import DEVICE_ENTER, DEVICE_LEAVE
from .hand import default_hand
from .hand.calibrate import DEFAULT_CALIBRATION_FRAMES
from .hand.model import HandModel
from .hand.warmup import length_mm, warmup_hands, warmup_model
from .leap.frame import Frame, HandFrame
from .leap.live import DEFAULT_CONNECT_TIMEOUT_S, DEFAULT_MAX_MESSAGE_BYTES, DEFAULT_URL, LeapConnectionError, LiveLeap
from .leap.recording import RecordingWriter, frame_record, parse_record
from .leap.stream import add_counts, ordered_counts
from .rules import ObjectProps
from .sim.scene import LoadedScene, load_scene_into
from .sim.world import Sim, SimConfig
from .summary import Agreement, Quantiles
from .tracking import HandTracker

#: An object counts as dropped when, after a release, it falls this far (m) below its height at the
#: release. Judgement: 10 mm is well above the ~1 mm an object settles by on its support and the few mm a
#: snapback moves it, and well below any fall off a hand.
DROP_FALL_M = 0.010
#: Metadata key of a live session's recording holding the hand models it used (``{side: HandModel.to_dict()}``),
#: so that replaying the file uses them again.
HAND_MODELS_KEY = "hand_models"
#: A live session says it is waiting (and checks its deadline) after this long without a valid frame (s):
#: ~55 Leap frame periods, long enough that ordinary jitter never triggers it, short enough to be seen at once.
WAIT_NOTICE_S = 0.5


#: The keys of an error summary and of a latency summary, and what each is (:meth:`vgrasp.summary.Quantiles.summary`).
ERROR_QUANTILES = {"median": "median", "p95": 0.95, "max": "max"}
LATENCY_QUANTILES = {"p50": 0.5, "p99": 0.99, "max": "max"}
#: A live session keeps its latest this many engine events (the report's ``events``): a session has no
#: end, and grasping emits several a second (grab.json's 3.4 s: 31 events, ~1.4 KB each in memory, a
#: ``rules_failing`` one carries its explain record). 10,000: ~14 MB, about 18 minutes of grab.json's
#: rate. Every event also goes to ``on_event`` as it happens (``vgrasp live`` prints the attach,
#: release, snapback and tracking-loss ones), and ``--record`` keeps the frames, whose replay gives
#: every event again (docs/sessions.md). Judgement call.
LIVE_EVENTS_KEPT = 10_000


def _summary(values, keys: dict) -> dict:
    v = np.asarray(values, dtype=float)
    q = Quantiles(exact_values=max(v.size, 1))
    q.add(v)
    return q.summary(keys)


def error_summary(errors_m) -> dict:
    """``{"median", "p95", "max"}`` in mm of an array of errors in metres (zeros when empty)."""
    return _summary(np.asarray(errors_m, dtype=float) * 1000.0, ERROR_QUANTILES)


class DeviceLatch:
    """The device's own gesture flag: on at strength ≥ 0.8, off again below 0.5 (the FSM's thresholds)."""

    def __init__(self):
        self.on: dict = {}

    def update(self, key, strength: float | None) -> bool | None:
        if strength is None:
            return None
        on = self.on.get(key, False)
        on = strength >= DEVICE_ENTER if not on else strength >= DEVICE_LEAVE
        self.on[key] = on
        return on


def agreement(pairs: list) -> float | None:
    """Share of ``(engine, device)`` pairs that agree, over those where the device said something."""
    a = Agreement()
    for engine, device in pairs:
        a.add(engine, device)
    return a.value


@dataclass
class ObjectTrack:
    """What a session follows of one scene object (see the module doc)."""

    name: str
    body_id: int
    z0: float  # m, centre-of-mass z at load
    max_z: float
    attached_s: float = 0.0
    dropped: bool = False
    release_z: float | None = None  # m, height at the latest release (None: not released since)

    def to_dict(self) -> dict:
        return {"name": self.name, "attached_s": round(self.attached_s, 6),
                "max_lift_mm": round(max(0.0, self.max_z - self.z0) * 1000.0, 3), "dropped": self.dropped}


class Session:
    """Physics hands, a scene and the grasp engine, stepped one frame at a time.

    Parameters
    ----------
    model_for : callable(HandFrame) -> HandModel
        The model of a hand (its hand id's calibration, a live warm-up's model, a side's default).
    scene : Scene, shipped name, path, or None
        The objects (None: an empty world, the hand alone).
    grasp_config : GraspConfig, optional
        The rules; default: the scene's ``[engine]`` table, else the built-in defaults.
    sides : tuple of str
        The sides to track.

    Use as a context manager (the Sim is closed at exit).
    """

    def __init__(self, model_for: Callable[[HandFrame], HandModel], *, scene=None,
                 sim_config: SimConfig | None = None, grasp_config: GraspConfig | None = None,
                 sides=("right", "left"), view=None, max_events: int | None = None):
        self.view = view  # a vgrasp.view.feed.ViewFeed (or None): given every frame after the engine
        self.sim = Sim(sim_config or SimConfig())
        try:
            self.scene: LoadedScene | None = None if scene is None else load_scene_into(self.sim, scene)
            self.tracker = HandTracker(self.sim, model_for, sides=sides)
            if grasp_config is None and self.scene is not None:
                grasp_config = self.scene.scene.engine
            self.engine = GraspEngine(self.tracker, grasp_config, max_events=max_events)
        except BaseException:
            self.sim.close()
            raise
        self.tracks: dict[int, ObjectTrack] = {}
        self.names: dict[int, str] = {}
        for o in () if self.scene is None else self.scene.objects:
            self.names[o.body_id] = o.name
            if o.entry.fixed:
                continue
            m = o.entry.spec.material
            self.engine.register_object(o.body_id, ObjectProps(mass=o.body.mass, friction=m.friction,
                                                               material=m.name))
            z = self._com_z(o.body_id)
            self.tracks[o.body_id] = ObjectTrack(o.name, o.body_id, z, z)
        self._pos = self.sim.client.getBasePositionAndOrientation
        # this frame's (position, orientation) of every tracked object's base (centre-of-mass frame), read
        # once after the engine; the browser view sends these instead of reading them again (docs/view.md)
        self.object_poses: dict[int, tuple] = {}
        self._t_last: float | None = None
        self.frames = 0
        # measurements, in bounded summaries (vgrasp.summary): errors in mm
        self.kinematic = Quantiles()
        self.tracking_free = Quantiles()
        self.tracking_contact = Quantiles()
        self.frames_per_side: dict[str, int] = {}
        self._grab, self._pinch = DeviceLatch(), DeviceLatch()
        self.grab_agreement, self.pinch_agreement = Agreement(), Agreement()

    # -- lifecycle -------------------------------------------------------------------------------
    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _com_z(self, body: int) -> float:
        return float(self.sim.client.getBasePositionAndOrientation(body)[0][2])

    # -- per frame -------------------------------------------------------------------------------
    def step(self, frame: Frame) -> list[Event]:
        """Drive the hands, step the physics to the frame's time, run the engine; this frame's events."""
        self.tracker.step(frame)
        events = self.engine.step(frame)
        self.frames += 1
        self._follow_objects(frame.timestamp, events)
        if self.view is not None:
            self.view.publish(self, frame, events)
        return events

    def _follow_objects(self, t: float, events: list[Event]) -> None:
        if not self.tracks:
            self._t_last = t
            return
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        self._t_last = t
        held = self.engine.held_objects()
        released = {e.object for e in events if e.kind == "release"}
        poses = self.object_poses
        for body, tr in self.tracks.items():
            poses[body] = pose = self._pos(body)
            z = float(pose[0][2])
            if body in held:
                tr.attached_s += dt
            if z > tr.max_z:
                tr.max_z = z
            if body in released:
                tr.release_z = z
            elif tr.release_z is not None and body not in held and tr.release_z - z > DROP_FALL_M:
                tr.dropped = True
            if body in held:
                tr.release_z = None

    def touching(self, side: str) -> bool:
        """Whether ``side``'s physics hand touches any body (an object, the table, the other hand)."""
        # the engine's read of this physics state (asked of PyBullet once, shared with the grasp engine)
        return side in self.tracker.bodies and len(self.engine.contact_points(side)) > 0

    def measure(self, frame: Frame) -> None:
        """Record this frame's errors and gesture agreement (after :meth:`step`)."""
        for h in frame.hands:
            body = self.tracker.bodies.get(h.side)
            if body is None:
                continue
            gs = self.engine.last_step.get(h.side)
            key = (h.side, h.hand_id)
            if gs is not None:
                self.grab_agreement.add(gs.grab_on, self._grab.update(key, h.grab_strength))
                self.pinch_agreement.add(gs.pinch_on, self._pinch.update(key, h.pinch_strength))
            q = body.target_angles
            self.kinematic.add(np.linalg.norm(body.model.fk_world(q, h.palm_position, h.palm2world) - h.joints,
                                              axis=-1) * 1000.0)
            err = np.linalg.norm(body.fingertips() - h.tips, axis=-1) * 1000.0
            (self.tracking_contact if self.touching(h.side) else self.tracking_free).add(err)
            self.frames_per_side[h.side] = self.frames_per_side.get(h.side, 0) + 1

    # -- reports ---------------------------------------------------------------------------------
    def event_dicts(self, events=None) -> list[dict]:
        """The engine's event records (``Event.to_dict``) with ``"object_name"`` added."""
        out = []
        for e in self.engine.events if events is None else events:
            d = e.to_dict()
            if e.object is not None:
                d["object_name"] = self.names.get(e.object)
            out.append(d)
        return out

    def objects_report(self) -> list[dict]:
        return [tr.to_dict() for tr in self.tracks.values()]

    def errors_report(self) -> dict:
        """``kinematic_error_mm``, ``tracking_error_mm`` (no contact), ``tracking_error_in_contact_mm``: ``{"median",
        "p95", "max"}`` each, exact up to :data:`vgrasp.summary.EXACT_VALUES` values, within 0.1 % beyond."""
        return {"kinematic_error_mm": self.kinematic.summary(ERROR_QUANTILES),
                "tracking_error_mm": self.tracking_free.summary(ERROR_QUANTILES),
                "tracking_error_in_contact_mm": self.tracking_contact.summary(ERROR_QUANTILES)}

    def scene_report(self) -> dict:
        """The scene keys of a report: ``scene``, ``objects``, ``events``."""
        return {"scene": None if self.scene is None else self.scene.scene.name,
                "objects": self.objects_report(), "events": self.event_dicts()}


def latency_summary(latencies_s) -> dict:
    """``{"p50", "p99", "max"}`` in ms of per-frame latencies in seconds (zeros when empty)."""
    return _summary(np.asarray(latencies_s, dtype=float) * 1000.0, LATENCY_QUANTILES)


class _LiveStream:
    """Frames of a :class:`LiveLeap`, through drops and silences, until a deadline or a stop request.

    Yields frames and ``None`` ticks (every :data:`WAIT_NOTICE_S` without a frame). Before the first frame a
    service that never answers within the connect timeout raises :class:`LeapConnectionError`; after it, a
    service gone silent or away is waited for (``on_notice``) and reconnected, never an error.
    """

    def __init__(self, live: LiveLeap, connect_timeout_s: float, on_notice, should_stop):
        self.live = live
        self.connect_timeout_s = connect_timeout_s
        self.on_notice = on_notice or (lambda kind, info: None)
        self.should_stop = should_stop
        self.first_frame = False
        self.waiting = False
        self._last_frame = time.monotonic()

    def __iter__(self):
        while not self.should_stop():
            self.live.connect_timeout_s = self.connect_timeout_s
            try:
                for f in self.live.frames(tick_s=WAIT_NOTICE_S):
                    if f is None:
                        self._idle()
                    else:
                        self.first_frame = True
                        self._last_frame = time.monotonic()
                        if self.waiting:
                            self.waiting = False
                            self.on_notice("hands", {})
                    yield f
                    if self.should_stop():
                        return
            except LeapConnectionError as exc:
                if not self.first_frame:
                    raise
                self._idle(str(exc))
                yield None

    def _idle(self, why: str = "") -> None:
        if not self.waiting and time.monotonic() - self._last_frame >= WAIT_NOTICE_S:
            self.waiting = True
            self.on_notice("waiting", {"reason": why or "no frame with a hand", "reconnects": self.live.reconnects})


def run_live(url: str = DEFAULT_URL, *, scene=None, seconds: float | None = None, record=None,
             side: str | None = None, calibration_frames: int = DEFAULT_CALIBRATION_FRAMES,
             connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S, grasp_config: GraspConfig | None = None,
             sim_config: SimConfig | None = None, filter_config: FilterConfig | None = None,
             on_event: Callable[[dict], None] | None = None, on_notice: Callable[[str, dict], None] | None = None,
             should_stop: Callable[[], bool] | None = None,
             max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES, view=None) -> dict:
    """A live session: the Leap service at ``url`` drives the physics hands among ``scene``'s objects.

    Parameters
    ----------
    seconds : float, optional
        Stop after this much wall time of the session proper (after the warm-up); default: until
        ``should_stop()`` says so (the CLI: Ctrl-C).
    record : path, optional
        Write the session's frames (own format) there, as they arrive.
    side : "right" | "left", optional
        The hand the warm-up calibrates (default: the first hand seen); the other side keeps its default model.
    calibration_frames : int
        Frames of that hand the warm-up calibrates from (0: no warm-up, the default model).
    on_event : callable(dict)
        Each engine event record as it happens (``Session.event_dicts``).
    max_message_bytes : int
        A live message longer than this is refused unread, counted (``dropped["oversized"]``) and the service
        reconnected (:class:`~vgrasp.leap.live.LiveLeap`).
    on_notice : callable(kind, info)
        ``("calibrating", {"side", "frames"})``, ``("calibrated", calibration)``, ``("started",
        {"t_first_frame"})`` (the session's first frame), ``("waiting", {"reason", "reconnects"})``, ``("hands", {})``
        (frames again after a wait).

    Returns
    -------
    dict
        ``{"frames", "seconds", "reconnects", "record", "latency_ms": {"p50", "p99", "max"}, "cpu_ms", "calibration",
        "events", "events_total", "events_dropped", "scene", "objects", "url", "read", "dropped", "dropped_hands",
        "warmup_frames", "filtered", "t_first_frame"}``: ``events`` = the latest :data:`LIVE_EVENTS_KEPT` events
        (``events_total`` of them in all, ``events_dropped`` the older ones not kept); ``frames`` =
        frames the session stepped, ``latency_ms`` = per frame, from the frame read off the socket to physics and
        engine done; ``cpu_ms`` = the same span in the session thread's CPU time (``latency_ms`` above it is time the
        thread waited: for a core, or for the interpreter lock); ``dropped`` = frames the validator refused (by reason), ``filtered`` = frames the velocity
        filter removed, ``dropped_hands`` = hands the validator or the filter removed from frames that went on.

    Raises
    ------
    InputError
        No Leap service answered within ``connect_timeout_s`` (:class:`LeapConnectionError`), a bad scene.
    """
    from .objects.scenes import load_scene

    if seconds is not None and not seconds > 0:
        raise InputError(f"seconds must be > 0, got {seconds!r}")
    scene = None if scene is None else load_scene(scene)
    notice = on_notice or (lambda kind, info: None)
    stop_at: list = [None]  # the session's wall deadline, set once the warm-up is done

    def stopped() -> bool:
        if should_stop is not None and should_stop():
            return True
        return stop_at[0] is not None and time.monotonic() >= stop_at[0]

    live = LiveLeap(url, connect_timeout_s=connect_timeout_s, max_message_bytes=max_message_bytes)
    stream = _LiveStream(live, connect_timeout_s, notice, stopped)
    frames = iter(stream)
    try:
        first = next(f for f in frames if f is not None) if not stopped() else None
        calibration, models, warmup_n, pending = _warm_up(frames, first, side, calibration_frames, notice)
        writer = None
        if record is not None:
            writer = RecordingWriter(record, metadata={
                "source": "live", "url": url, "scene": None if scene is None else scene.name,
                HAND_MODELS_KEY: {s: m.to_dict() for s, m in models.items()}, "calibration": calibration})
        flt = FrameFilter(filter_config or FilterConfig())
        latencies = Quantiles()  # ms
        cpu = Quantiles()  # ms, the same span in this thread's CPU time
        filtered = 0
        t_first = None
        used = {s: HandModel.from_dict(m.to_dict()) for s, m in models.items()}  # as a replay of the record reads them
        with Session(lambda h: used[h.side], scene=scene, sim_config=sim_config, grasp_config=grasp_config,
                     view=view, max_events=LIVE_EVENTS_KEPT) as session:
            if seconds is not None:
                stop_at[0] = time.monotonic() + seconds
            t_start = time.monotonic()
            try:
                for fr in itertools.chain(pending, frames):
                    if fr is None:
                        continue
                    t_read, c_read = time.perf_counter(), time.thread_time()
                    if t_first is None:
                        t_first = fr.timestamp
                        notice("started", {"t_first_frame": t_first})
                    # recording: step the frame as a replay of the record will read it (the reader re-normalises
                    # the stored palm vectors, which can move their last bit), so that replay is bit-identical
                    f = flt.apply(parse_record(frame_record(fr))[0] if writer is not None else fr)
                    if f is not None:
                        events = session.step(f)
                        t_done, c_done = time.perf_counter(), time.thread_time()
                        latencies.add((t_done - t_read) * 1000.0)
                        cpu.add((c_done - c_read) * 1000.0)
                        if on_event is not None:
                            for d in session.event_dicts(events):
                                on_event(d)
                    else:
                        filtered += 1
                    if writer is not None:
                        writer.write(fr)
            finally:
                if writer is not None:
                    writer.close()
            wall = time.monotonic() - t_start
            report = {
                "frames": session.frames, "seconds": round(wall, 4), "reconnects": live.reconnects,
                "record": None if record is None else str(record), "latency_ms": latencies.summary(LATENCY_QUANTILES),
                "cpu_ms": cpu.summary(LATENCY_QUANTILES),
                "calibration": calibration, "events": session.event_dicts(),
                "events_total": session.engine.events_total,
                "events_dropped": session.engine.events_total - len(session.engine.events), "url": url,
                "scene": None if scene is None else scene.name, "objects": session.objects_report(),
                "read": live.stream.read, "dropped": ordered_counts(live.stream.dropped),
                "dropped_hands": add_counts(live.stream.dropped_hands, flt.dropped_hands),
                "warmup_frames": warmup_n, "filtered": filtered, "t_first_frame": t_first,
            }
    finally:
        live.close()
    return report


def _warm_up(frames, first: Frame | None, side: str | None, n: int, notice) -> tuple[dict, dict, int, list]:
    """The warm-up: ``(calibration, {side: model} for both sides, frames consumed, frames left for the session)``."""
    if first is None:
        side = side or "right"
        models = {s: default_hand(s) for s in ("right", "left")}
        return ({"side": side, "frames": 0, "model": "default", "reason": "the session ended before any frame",
                 "thumb_metacarpal_mm": length_mm(models[side].thumb_metacarpal)}, models, 0, [])
    side = side or first.hands[0].side
    models = {s: default_hand(s) for s in ("right", "left")}
    if n == 0:
        return ({"side": side, "frames": 0, "model": "default", "reason": "calibration_frames = 0 (no warm-up)",
                 "thumb_metacarpal_mm": length_mm(models[side].thumb_metacarpal)}, models, 0, [first])
    notice("calibrating", {"side": side, "frames": n})

    def chained():
        yield first
        for f in frames:
            if f is not None:
                yield f

    it = chained()
    try:
        hands, skipped = warmup_hands(it, side, n, timeout_s=float("inf"))
    except InputError as exc:  # the session ended (deadline, stop) during the warm-up
        cal = {"side": side, "frames": 0, "model": "default", "reason": " ".join(str(exc).split()),
               "thumb_metacarpal_mm": length_mm(models[side].thumb_metacarpal)}
        notice("calibrated", cal)
        return cal, models, 0, []
    model, info = warmup_model(hands, models[side])
    models[side] = model
    cal = {"side": side, **info, "skipped_frames": skipped}
    notice("calibrated", cal)
    return cal, models, len(hands) + skipped, []


__all__ = ["DROP_FALL_M", "HAND_MODELS_KEY", "WAIT_NOTICE_S", "latency_summary", "run_live", "DeviceLatch", "ObjectTrack", "Session", "agreement", "error_summary"]
