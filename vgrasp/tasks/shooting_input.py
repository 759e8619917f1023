"""Other hand inputs for the shooting task's gesture mode (issue 5 item 6): a recorded hand or the live Leap.

The gesture mode's pipeline (:func:`vgrasp.tasks.shooting._gesture_operation`: hand world + grasp engine,
eq 11 incremental mapping to the arm, index-curl trigger) takes its hand frames from a **hand source**:
``begin(scene, t0, holding=...)``, ``tick(t, seen_error_uv, grasped) -> HandFrame | None``, ``log``. The
simulated operator (:class:`~vgrasp.operators.human.GestureOperator`) is one; :class:`StreamHand` is the
other, over any time-stamped stream of validated frames:

* a **recording** (any file :func:`~vgrasp.leap.playback.read_recording` reads), replayed in its own time
  and looped at its end (timestamps continued one mean frame period after the last, like
  :class:`~vgrasp.leap.live.ReplayServer` with ``loop=True``), the hand models calibrated per
  ``(side, hand_id)`` from the whole file (:func:`vgrasp.replay.calibrate_all`);
* the **live service** (:class:`~vgrasp.leap.live.LiveLeap`), paced by the arriving frames (so the trial
  runs in real time), with the side's default hand model (no offline calibration is possible).

Time and placement
------------------
The control loop ticks at the task's rate; each tick takes the newest stream frame whose timestamp is at or
before the tick's time (sample and hold; on a live stream this waits for the first frame after the tick,
≤ one frame period). Operations follow each other along one continuous stream: an operation starts at the
stream's next frame (its time origin) and ends at its shot (or the task's ``max_operation_s``).

The recorded hand is *placed*: at the first tick of each operation that sees the followed hand, a rigid
transform is fixed that takes that palm pose (position and orientation) onto the task's grasp palm pose
(:func:`~vgrasp.tasks.shooting.grasp_palm_pose`, palm down over the upside-down gun's grip); every frame of
the operation is moved by it (positions, directions, joints, bones, velocity). So the hand's motion is
replayed relative to where it started: with ``grasp = "engine"`` its closing happens where the designed
grasp closes, and the engine decides whether that is a grasp; with ``grasp = "none"`` the gun is at the
flange from the start and the motion only drives the mapping and the trigger.

A frame without the followed hand gives ``None``: the hand world steps without it (the engine sees the
hand leave), the mapping target and the trigger hold.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..leap.frame import Frame, HandFrame
from .shooting import (
    ArmScene,
    ShootingConfig,
    _gesture_operation,
    _tick_hook,
    start_offsets,
)

#: The sides a source may follow.
SIDES = ("right", "left")
#: The source kinds.
KINDS = ("recording", "live")
#: A hand counts as open when the largest flexion sum (mcp + pip + dip, retargeted by its model) of the index
#: to pinky fingers is at most this (rad). Judgement: the scripted grip posture closes the middle to pinky
#: to 142–155° and holds the index at 60° (vgrasp.operators.human.GRIP_POSTURE), so ≤ 60° on every finger
#: is well short of closing round the grip. Measured on the shared recordings: grab starts at 16°, pinch
#: at 55°, HandSplay / flapping stay below 50°, waiting-short never goes below 78°.
OPEN_HAND_FLEXION_RAD = math.radians(60.0)
#: Loop-period fallback when a recording has a single frame (s): a Leap's 110 Hz frame period.
SINGLE_FRAME_PERIOD_S = 1.0 / 110.0


# --- placing a hand --------------------------------------------------------------------------------------
def placement(hand: HandFrame, position, rotation) -> tuple[np.ndarray, np.ndarray]:
    """The rigid transform ``x ↦ R x + p`` (R (3, 3), p (3,) m) taking ``hand``'s palm pose onto the palm
    pose (``position`` (3,) m, ``rotation`` palm2world (3, 3))."""
    R = np.asarray(rotation, dtype=float) @ hand.palm2world.T
    p = np.asarray(position, dtype=float) - R @ hand.palm_position
    return R, p


def place(hand: HandFrame, R: np.ndarray, p: np.ndarray) -> HandFrame:
    """``hand`` moved by the rigid transform ``x ↦ R x + p``: positions, unit vectors, velocity, bone
    bases (rows = axes, world coordinates)."""
    return HandFrame(
        side=hand.side, hand_id=hand.hand_id, palm_position=R @ hand.palm_position + p,
        palm_normal=R @ hand.palm_normal, palm_direction=R @ hand.palm_direction,
        palm_velocity=R @ hand.palm_velocity, joints=hand.joints @ R.T + p,
        carp=None if hand.carp is None else hand.carp @ R.T + p,
        bases=None if hand.bases is None else hand.bases @ R.T,
        grab_strength=hand.grab_strength, pinch_strength=hand.pinch_strength, extended=hand.extended,
        confidence=hand.confidence)


def lap_period(frames) -> float:
    """One lap of a looped recording (s): its duration plus one mean frame period."""
    frames = tuple(frames)
    if not frames:
        raise ValueError("cannot loop an empty frame sequence")
    n = len(frames)
    span = frames[-1].timestamp - frames[0].timestamp
    return span + (span / (n - 1) if n > 1 else SINGLE_FRAME_PERIOD_S)


def looped(frames, *, laps: int | None = None) -> Iterator[Frame]:
    """The frames again and again, timestamps continued: lap n is shifted by n × (duration + one mean
    frame period). ``laps`` None = for ever."""
    frames = tuple(frames)
    lap_s = lap_period(frames)
    lap = 0
    while laps is None or lap < laps:
        shift = lap * lap_s
        for f in frames:
            yield f if lap == 0 else Frame(timestamp=f.timestamp + shift, frame_id=f.frame_id, hands=f.hands)
        lap += 1


# --- the stream hand -----------------------------------------------------------------------------------------
class StreamHand:
    """A hand source over time-stamped frames (see the module docstring).

    Parameters
    ----------
    frames : iterable of :class:`~vgrasp.leap.frame.Frame`, timestamps increasing (s); iterated lazily
        (a live stream blocks in ``next``).
    side : "right" | "left" — the hand followed.
    model_for : callable ``HandFrame -> HandModel`` (the calibrated model of the frame's hand id).

    Attributes
    ----------
    log : list of (t, state) — the operation's events ("start", "placed", "lost", "found"); the task counts
        "move" entries as corrections, of which a stream has none.
    ticks, missing, waiting : control ticks of the operation, those without the followed hand, and (grasp
        protocol) those before the hand first showed open — the hand is not at the gun until then, so an
        operation that starts in a fist must open before it can close on the gun (a hand placed closed
        would be spawned round the grip).
    """

    def __init__(self, frames: Iterable[Frame], side: str, model_for: Callable[[HandFrame], object]):
        if side not in SIDES:
            raise ValueError(f"side must be one of {list(SIDES)}, got {side!r}")
        self._it = iter(frames)
        self.side = side
        self.model_for = model_for
        self._pending: Frame | None = None
        self._current: Frame | None = None
        self._ended = False
        self.log: list[tuple[float, str]] = []
        self.ticks = self.missing = self.waiting = 0
        self.origin = None
        self._X = None

    def _peek(self) -> Frame | None:
        if self._pending is None and not self._ended:
            self._pending = next(self._it, None)
            self._ended = self._pending is None
        return self._pending

    def is_open(self, hand: HandFrame) -> bool:
        """The index to pinky flexion sums are all at most :data:`OPEN_HAND_FLEXION_RAD`."""
        q = self.model_for(hand).retarget(hand)
        return float(np.max(q[1:, 1] + q[1:, 2] + q[1:, 3])) <= OPEN_HAND_FLEXION_RAD

    def begin(self, scene, t0: float = 0.0, *, holding: bool = False) -> None:
        """Start an operation at operation time ``t0``: its origin is the stream's next frame; the hand
        will be placed onto ``scene.grasp_position`` / ``grasp_rotation`` (both protocols: with
        ``holding`` the hand already holds the gun there, else it must close on it there)."""
        nxt = self._peek()
        if nxt is None:
            raise InputError("the hand stream ended: no frame left for the next operation")
        self.origin = nxt.timestamp - t0
        self._current = None
        self._goal = (np.asarray(scene.grasp_position, dtype=float), np.asarray(scene.grasp_rotation, dtype=float))
        self._X = None
        self._lost = False
        self._need_open = not holding
        self.log = [(t0, "start")]
        self.ticks = self.missing = self.waiting = 0

    def tick(self, t: float, seen_error_uv=None, grasped: bool = False) -> HandFrame | None:
        """The followed hand at operation time ``t`` (s), placed; None when the frame held has no such hand.
        ``seen_error_uv`` and ``grasped`` are what a simulated operator would use; a recorded or live hand
        acts on its own."""
        ts = self.origin + t
        while True:
            nxt = self._peek()
            if nxt is None or nxt.timestamp > ts + 1e-12:
                break
            self._current, self._pending = nxt, None
        if self._current is None:  # the origin frame is the first; before it nothing is held
            self._current, self._pending = self._peek(), None
        self.ticks += 1
        hand = None if self._current is None else self._current.hand(self.side)
        if hand is None:
            self.missing += 1
            if not self._lost:
                self.log.append((t, "lost"))
                self._lost = True
            return None
        if self._lost:
            self.log.append((t, "found"))
            self._lost = False
        if self._X is None:
            if self._need_open and not self.is_open(hand):
                self.waiting += 1
                return None  # the hand comes to the gun only once it is open
            self._X = placement(hand, *self._goal)
            self.log.append((t, "placed"))
        return place(hand, *self._X)


# --- the input spec and the trial ---------------------------------------------------------------------------
@dataclass(frozen=True)
class HandInput:
    """Where the gesture mode's hand comes from.

    kind : "recording" (``source`` = a file path) or "live" (``source`` = ``ws://HOST:PORT/v6.json``).
    side : the hand followed; None = the side of the stream's first hand.
    connect_timeout_s : live only: give up when no frame arrives for this long (s) — the
        :class:`~vgrasp.leap.live.LiveLeap` rule (SPEC §8 default 10 s).
    """

    kind: str
    source: str
    side: str | None = None
    connect_timeout_s: float = 10.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {list(KINDS)}, got {self.kind!r}")
        if not isinstance(self.source, str) or not self.source:
            raise ValueError(f"source must be a non-empty path or URL, got {self.source!r}")
        if self.side is not None and self.side not in SIDES:
            raise ValueError(f"side must be one of {list(SIDES)} or None, got {self.side!r}")
        v = self.connect_timeout_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise ValueError(f"connect_timeout_s must be a positive number, got {v!r}")

    def to_dict(self) -> dict:
        return {"kind": self.kind, "source": self.source, "side": self.side,
                "connect_timeout_s": float(self.connect_timeout_s)}


def _first_side(frames, wanted: str | None) -> str:
    for f in frames:
        for h in f.hands:
            if wanted is None or h.side == wanted:
                return h.side
    raise InputError(f"no {wanted} hand in the stream" if wanted else "no hand in the stream")


def run_input_trial(config: ShootingConfig, hand_input: HandInput, *, on_tick=None, trace: list | None = None) -> dict:
    """All ``config.shots`` operations of the gesture mode driven by a recorded or live hand.

    Returns :func:`~vgrasp.tasks.shooting.run_trial`'s dict (subject 0, mode "gesture", the same shot
    records with the start offsets of subject 0) plus ``"input"``: ``{"kind", "source", "side", "hand_ids"}`` and,
    for a recording, ``layout``, ``fps``, ``duration_s``, ``frames``, ``stream_end_s`` (recording time of
    the last frame used, counted across laps) and ``laps`` (laps begun); live: ``read``, ``dropped``,
    ``reconnects``. Per shot also ``fired`` (False: the operation timed out),
    ``missing_ticks`` and ``waiting_ticks`` (:class:`StreamHand`).

    Raises
    ------
    InputError
        A bad recording file; no service answered / the live stream stopped (``LeapConnectionError``);
        no hand of the wanted side.
    """
    from ..hand import default_hand

    t_wall = time.perf_counter()
    info = {"kind": hand_input.kind, "source": hand_input.source}
    live = None
    if hand_input.kind == "recording":
        from ..leap.playback import read_recording
        from ..replay import calibrate_all

        rec = read_recording(hand_input.source)
        side = _first_side(rec.frames, hand_input.side)
        models = calibrate_all(rec.frames)
        frames: Iterable[Frame] = looped(rec.frames)
        info.update(layout=rec.layout, fps=round(float(rec.fps), 4), duration_s=round(float(rec.duration_s), 6),
                    frames=len(rec.frames))

        def model_for(h):
            return models.get((h.side, h.hand_id)) or default_hand(h.side)
    else:
        from ..leap.live import LiveLeap

        live = LiveLeap(hand_input.source, connect_timeout_s=hand_input.connect_timeout_s)
        stream = live.frames()
        first = next(stream)  # raises LeapConnectionError (an InputError) when no service answers
        side = hand_input.side
        if side is None:
            side = first.hands[0].side  # a validated frame has at least one hand
        models = {}

        def _chain(f0, it):
            yield f0
            yield from it

        frames = _chain(first, stream)

        def model_for(h):
            return default_hand(h.side)
    hand_ids: list = []

    def model_for_logged(h):
        key = (h.side, h.hand_id)
        if key not in hand_ids:
            hand_ids.append(key)
        return model_for(h)

    source = StreamHand(frames, side, model_for_logged)
    model = default_hand(side) if not models else next((m for (s, _), m in models.items() if s == side), default_hand(side))
    offsets = start_offsets(config, 0)
    arm = ArmScene(config)
    shots, sim_time = [], 0.0
    try:
        for i in range(config.shots):
            user_hook = _tick_hook(on_tick, i + 1, "gesture")
            ends: list = []

            def hook(t, k, event, *a, _user=user_hook, _ends=ends, **kw):
                if event in ("shot", "timeout"):
                    _ends.append(event)
                if _user is not None:
                    _user(t, k, event, *a, **kw)

            rec_ = _gesture_operation(config, arm, source, model, offsets[i], trace, hook, model_for=model_for_logged)
            shots.append({"subject": 0, "mode": "gesture", "index": i + 1, **rec_, "fired": ends == ["shot"],
                          "missing_ticks": source.missing, "waiting_ticks": source.waiting})
            sim_time += rec_["time_s"]
    finally:
        arm.close()
        if live is not None:
            live.close()
    info["side"] = side
    info["hand_ids"] = [hid for _, hid in hand_ids]
    if hand_input.kind == "recording":
        used = source._current
        info["stream_end_s"] = None if used is None else round(float(used.timestamp - rec.frames[0].timestamp), 6)
        info["laps"] = None if used is None else int((used.timestamp - rec.frames[0].timestamp)
                                                      // lap_period(rec.frames)) + 1
    else:
        info.update(read=live.stream.read, dropped={k: int(v) for k, v in live.stream.dropped.items() if v},
                    reconnects=live.reconnects)
    return {"subject": 0, "mode": "gesture", "shots": shots, "sim_time_s": sim_time,
            "wall_s": time.perf_counter() - t_wall, "subject_params": {}, "input": info}


__all__ = ["HandInput", "StreamHand", "looped", "place", "placement", "run_input_trial"]
