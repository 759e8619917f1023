"""The one validated frame type every input source produces.

A :class:`Frame` holds zero or more :class:`HandFrame` s in SI units and world axes (z-up). Values are
converted from Leap units exactly once, in :meth:`HandFrame.from_leap`. Construction validates
everything; a bad value raises :class:`FrameError` whose ``reason`` is a short key that readers count
per frame (see :data:`DROP_REASONS`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from ..units import (FINGERS, LEAP2WORLD_AXES, LEAP2WORLD_SIGN, MM, US, leap_point_to_world, leap_vector_to_world,
                     mat_to_quat, palm_basis)

#: Why a frame (or a hand in it) was dropped. Readers and filters count drops under these keys.
DROP_REASONS: tuple[str, ...] = (
    "no_hand",  # a frame without any (valid) hand
    "non_finite",  # NaN or inf anywhere in a hand
    "bad_shape",  # a field with the wrong length / nesting, or the wrong type
    "zero_normal",  # palm normal or direction of (near) zero length, or parallel to each other
    "missing_finger",  # a hand without all five fingers
    "bad_side",  # hand type is neither "right" nor "left"
    "duplicate_timestamp",  # same timestamp as the previous frame
    "backwards_timestamp",  # timestamp earlier than the previous frame
    "velocity_cutoff",  # seed 001 eqs 5-6: palm jumped further than V_cutoff
    "malformed",  # a frame that is not an object / lacks required keys
)

SIDES = ("right", "left")

#: A unit vector from the device may be off by rounding; beyond this relative error it is refused.
UNIT_TOLERANCE = 0.05
#: Below this length (unitless, of a nominally unit vector) a normal/direction counts as zero.
ZERO_VECTOR = 0.5
#: Beyond this |cos| between palm normal and palm direction (60°; Leap's are perpendicular) the
#: palm frame is refused as ill-defined.
PARALLEL_MAX = 0.5

#: Where each field lies in the float64 data block of a hand from the compiled parser
#: (``vgrasp._accel.frame_v6``): name -> (start, shape). World axes and SI units, as the fields.
FAST_LAYOUT: dict[str, tuple[int, tuple[int, ...]]] = {
    "palm_position": (0, (3,)), "palm_normal": (3, (3,)), "palm_direction": (6, (3,)),
    "palm_velocity": (9, (3,)), "joints": (12, (5, 4, 3)), "palm2world": (72, (3, 3)), "palm_quat": (81, (4,)),
    "carp": (85, (5, 3)), "bases": (100, (5, 4, 3, 3)),
}
#: name -> (slice of the data block, shape), from FAST_LAYOUT
_FAST_PARTS = {k: (slice(i, i + math.prod(sh)), sh) for k, (i, sh) in FAST_LAYOUT.items()}
_OPTIONAL_FAST = ("carp", "bases")  # present only when the source has them (the has_carp / has_bases flags)
_FAST_FIELDS = tuple((k, part, sh) for k, (part, sh) in _FAST_PARTS.items() if k not in _OPTIONAL_FAST)


class FrameError(ValueError):
    """A frame or hand failed validation. ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, reason: str, message: str):
        if reason not in DROP_REASONS:
            raise ValueError(f"unknown drop reason {reason!r}")
        super().__init__(message)
        self.reason = reason


def _raw(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape`` (finiteness not checked yet)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise FrameError("bad_shape", f"{name} must be numbers of shape {shape}, got {value!r:.80}") from exc
    if a.shape != shape:
        raise FrameError("bad_shape", f"{name} must have shape {shape}, got {a.shape}")
    return a


def _array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    a = _raw(name, value, shape)  # always a copy: the frame's arrays are its own, read-only
    if not np.isfinite(a).all():
        raise FrameError("non_finite", f"{name} has non-finite values")
    a.setflags(write=False)
    return a


def _unit(name: str, value) -> np.ndarray:
    a = _array(name, value, (3,))
    x, y, z = a.tolist()
    n = math.sqrt(x * x + y * y + z * z)
    if n < ZERO_VECTOR:
        raise FrameError("zero_normal", f"{name} must be a unit 3-vector, got {np.round(a, 6).tolist()}")
    if abs(n - 1.0) > UNIT_TOLERANCE:
        raise FrameError("bad_shape", f"{name} must be a unit 3-vector, got length {n:.4f}")
    a = a / n
    a.setflags(write=False)
    return a


def _strength(name: str, value) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise FrameError("bad_shape", f"{name} must be a number, got {value!r:.40}") from exc
    if not np.isfinite(v):
        raise FrameError("non_finite", f"{name} is not finite")
    return min(1.0, max(0.0, v))


@dataclass(frozen=True, eq=False)
class HandFrame:
    """One tracked hand in world coordinates (metres, z-up).

    Attributes
    ----------
    side : "right" | "left"
    hand_id : int
        The device's hand id; a new id means the device refitted its hand model (SPEC §3).
    palm_position : (3,) m
    palm_normal : (3,) unit, out of the palm
    palm_direction : (3,) unit, from the palm toward the fingers
    palm_velocity : (3,) m/s
    joints : (5, 4, 3) m
        Per finger (thumb..pinky) the joints mcp, pip, dip, tip. For the thumb, Leap's zero-length
        metacarpal means ``mcp`` is the anatomical CMC joint and mcp→pip the anatomical metacarpal.
    carp : (5, 3) m or None
        Carpal (metacarpal base) positions when the source has them (layout 2).
    bases : (5, 4, 3, 3) or None
        Per finger and bone (metacarpal, proximal, intermediate, distal) the device's bone basis, rows
        = the basis x, y, z axes in world coordinates, when the source has them.
    grab_strength, pinch_strength : float in [0, 1] or None
        The device's own values when present.
    extended : tuple of 5 bool or None
        The device's per-finger ``extended`` flags when present.
    confidence : float in [0, 1]
    """

    side: str
    hand_id: int
    palm_position: np.ndarray
    palm_normal: np.ndarray
    palm_direction: np.ndarray
    palm_velocity: np.ndarray
    joints: np.ndarray
    carp: np.ndarray | None = None
    bases: np.ndarray | None = None
    grab_strength: float | None = None
    pinch_strength: float | None = None
    extended: tuple[bool, ...] | None = None
    confidence: float = 1.0
    palm2world: np.ndarray = field(init=False, repr=False)
    palm_quat: np.ndarray = field(init=False, repr=False)  #: palm2world as a quaternion (x, y, z, w)

    def __post_init__(self):
        self._validate(arrays_checked=False)

    def _validate(self, arrays_checked: bool) -> None:
        """Check and normalise every field. ``arrays_checked``: the five main arrays are already
        fresh, read-only, finite float arrays of the right shapes (:meth:`from_leap` checks them
        in one go), so only the unit vectors still need their length checks."""
        if self.side not in SIDES:
            raise FrameError("bad_side", f"hand side must be 'right' or 'left', got {self.side!r:.40}")
        try:
            hid = int(self.hand_id)
        except (TypeError, ValueError, OverflowError) as exc:
            raise FrameError("bad_shape", f"hand id must be an integer, got {self.hand_id!r:.40}") from exc
        set_ = object.__setattr__
        set_(self, "hand_id", hid)
        if not arrays_checked:
            set_(self, "palm_position", _array("palm_position", self.palm_position, (3,)))
            set_(self, "palm_velocity", _array("palm_velocity", self.palm_velocity, (3,)))
            set_(self, "joints", _array("joints", self.joints, (5, 4, 3)))
        set_(self, "palm_normal", _unit("palm_normal", self.palm_normal))
        set_(self, "palm_direction", _unit("palm_direction", self.palm_direction))
        if self.carp is not None:
            set_(self, "carp", _array("carp", self.carp, (5, 3)))
        if self.bases is not None:
            set_(self, "bases", _array("bases", self.bases, (5, 4, 3, 3)))
        set_(self, "grab_strength", _strength("grab_strength", self.grab_strength))
        set_(self, "pinch_strength", _strength("pinch_strength", self.pinch_strength))
        if self.extended is not None:
            ext = tuple(bool(e) for e in self.extended)
            if len(ext) != 5:
                raise FrameError("bad_shape", f"extended must have 5 flags, got {len(ext)}")
            set_(self, "extended", ext)
        conf = _strength("confidence", self.confidence)
        set_(self, "confidence", 1.0 if conf is None else conf)
        if abs(float(self.palm_normal @ self.palm_direction)) > PARALLEL_MAX:
            raise FrameError("zero_normal", "palm normal and direction are nearly parallel")
        p2w = palm_basis(self.palm_normal, self.palm_direction)
        p2w.setflags(write=False)
        set_(self, "palm2world", p2w)
        q = mat_to_quat(p2w)
        q.setflags(write=False)
        set_(self, "palm_quat", q)

    @classmethod
    def from_leap(
        cls,
        *,
        side: str,
        hand_id: int,
        palm_position_mm,
        palm_normal,
        palm_direction,
        palm_velocity_mm_s=(0.0, 0.0, 0.0),
        joints_mm,
        carp_mm=None,
        bases=None,
        grab_strength=None,
        pinch_strength=None,
        extended=None,
        confidence=1.0,
    ) -> "HandFrame":
        """Build a hand from Leap-frame values (mm, y-up) — the one place units and axes change.

        ``joints_mm`` is ``(5, 4, 3)`` (mcp, pip, dip, tip per finger, thumb first); ``bases`` is
        ``(5, 4, 3, 3)`` with rows = basis axes in Leap coordinates.
        """
        # one stacked (24, 3) array: a single conversion and rotation for the whole hand (this runs
        # for every tracked hand); values are validated once, by __post_init__
        try:
            rows = np.array([palm_position_mm, palm_normal, palm_direction, palm_velocity_mm_s,
                             *joints_mm[0], *joints_mm[1], *joints_mm[2], *joints_mm[3], *joints_mm[4]],
                            dtype=float)
        except (TypeError, ValueError, OverflowError, IndexError, KeyError):
            rows = None
        if rows is None or rows.shape != (24, 3) or len(joints_mm) != 5:
            for name, value, shape in (  # slow path: name the field that is wrong
                ("palm_position", palm_position_mm, (3,)),
                ("palm_normal", palm_normal, (3,)),
                ("palm_direction", palm_direction, (3,)),
                ("palm_velocity", palm_velocity_mm_s, (3,)),
                ("joints", joints_mm, (5, 4, 3)),
            ):
                _raw(name, value, shape)
            raise FrameError("bad_shape", "hand fields have the wrong shape")  # pragma: no cover
        if not np.isfinite(rows).all():
            bad = int(np.flatnonzero(~np.isfinite(rows).all(axis=1))[0])
            name = ("palm_position", "palm_normal", "palm_direction", "palm_velocity")[bad] if bad < 4 else "joints"
            raise FrameError("non_finite", f"{name} has non-finite values")
        w = rows[:, LEAP2WORLD_AXES] * LEAP2WORLD_SIGN  # = rows @ LEAP2WORLD_ROT.T, exactly (units.py)
        w[[0, 3]] *= MM
        w[4:] *= MM
        w.setflags(write=False)
        carp = None if carp_mm is None else leap_point_to_world(_raw("carp", carp_mm, (5, 3)))
        b = None if bases is None else leap_vector_to_world(_raw("bases", bases, (5, 4, 3, 3)))
        # build without __init__: the stacked array was checked above, so _validate skips the five
        # main arrays' per-field checks (the rest — units, strengths, flags, side, id — it does)
        self = object.__new__(cls)
        for name, value in (("side", side), ("hand_id", hand_id), ("palm_position", w[0]), ("palm_normal", w[1]),
                            ("palm_direction", w[2]), ("palm_velocity", w[3]), ("joints", w[4:].reshape(5, 4, 3)),
                            ("carp", carp), ("bases", b), ("grab_strength", grab_strength),
                            ("pinch_strength", pinch_strength), ("extended", extended), ("confidence", confidence)):
            object.__setattr__(self, name, value)
        self._validate(arrays_checked=True)
        return self

    @classmethod
    def _from_fast(cls, side, hand_id, data, grab, pinch, extended, confidence, has_carp, has_bases) -> "HandFrame":
        """A hand from the compiled parser's tuple (already validated there; see :mod:`vgrasp.accel`).

        ``data`` is bytes of float64 laid out as :data:`FAST_LAYOUT`; the arrays are read-only views of it.
        """
        a = np.frombuffer(data)  # read-only, as every HandFrame array
        self = object.__new__(cls)
        set_ = object.__setattr__
        set_(self, "side", side)
        set_(self, "hand_id", hand_id)
        for name, part, shape in _FAST_FIELDS:
            set_(self, name, a[part].reshape(shape))
        for name, present in zip(_OPTIONAL_FAST, (has_carp, has_bases)):
            part, shape = _FAST_PARTS[name]
            set_(self, name, a[part].reshape(shape) if present else None)
        set_(self, "grab_strength", grab)
        set_(self, "pinch_strength", pinch)
        set_(self, "extended", extended)
        set_(self, "confidence", confidence)
        return self

    @property
    def tips(self) -> np.ndarray:
        """Fingertip positions ``(5, 3)`` m, thumb first."""
        return self.joints[:, 3]

    def finger(self, name: str) -> np.ndarray:
        """Joint positions ``(4, 3)`` of one finger by name."""
        return self.joints[FINGERS.index(name)]


@dataclass(frozen=True, eq=False)
class Frame:
    """One tracking frame: a timestamp (s) and the valid hands in it (at most one per side)."""

    timestamp: float
    frame_id: int = 0
    hands: tuple[HandFrame, ...] = ()

    def __post_init__(self):
        try:
            t = float(self.timestamp)
        except (TypeError, ValueError) as exc:
            raise FrameError("malformed", f"timestamp must be a number, got {self.timestamp!r:.40}") from exc
        if not np.isfinite(t):
            raise FrameError("non_finite", "timestamp is not finite")
        object.__setattr__(self, "timestamp", t)
        object.__setattr__(self, "hands", tuple(self.hands))
        sides = [h.side for h in self.hands]
        if len(set(sides)) != len(sides):
            raise FrameError("bad_side", f"two hands of the same side in one frame: {sides}")

    @classmethod
    def _from_fast(cls, timestamp: float, frame_id: int, hands: tuple) -> "Frame":
        """A frame from the compiled parser (finite timestamp, at most one hand per side, checked there)."""
        self = object.__new__(cls)
        object.__setattr__(self, "timestamp", timestamp)
        object.__setattr__(self, "frame_id", frame_id)
        object.__setattr__(self, "hands", hands)
        return self

    @staticmethod
    def leap_timestamp(us) -> float:
        """Leap microseconds -> seconds."""
        return float(us) * US

    def hand(self, side: str) -> HandFrame | None:
        """The hand of that side, or ``None``."""
        for h in self.hands:
            if h.side == side:
                return h
        return None

    @property
    def sides(self) -> tuple[str, ...]:
        return tuple(h.side for h in self.hands)


def count_reasons(errors: Iterable[FrameError]) -> dict[str, int]:
    """Histogram of drop reasons."""
    out: dict[str, int] = {}
    for e in errors:
        out[e.reason] = out.get(e.reason, 0) + 1
    return out
