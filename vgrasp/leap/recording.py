"""The project's own recording format: JSON Lines of validated frames, robust to a kill.

Line 1 is a header object::

    {"format": "vgrasp-frames", "version": 1, "units": "m", "frame": "world z-up", "time": "s",
     "metadata": {...}}

and every further line is one :class:`~vgrasp.leap.frame.Frame` in world coordinates (SI units,
z-up), written and flushed as it happens::

    {"t": 12.345678, "id": 139225, "hands": [{"side": "right", "id": 12,
      "palm_position": [x, y, z], "palm_normal": [...], "palm_direction": [...],
      "palm_velocity": [...], "joints": [[[x, y, z] x 4] x 5], "carp": [[x, y, z] x 5] | null,
      "bases": [[[[...] x 3] x 3] x 4] x 5] | null, "grab_strength": g | null,
      "pinch_strength": p | null, "extended": [bool x 5] | null, "confidence": c}]}

Floats are written with ``repr`` precision, so a frame reads back equal to float precision. A
process killed mid-write leaves at worst a truncated last line, which the reader drops and counts
as ``malformed``. :func:`vgrasp.leap.playback.read_recording` recognises the format by its header
(layout ``"vgrasp"``) whatever the file is called.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import InputError
from .frame import Frame, FrameError, HandFrame
from .protocol import floats, integer, number, show

FORMAT_NAME = "vgrasp-frames"
FORMAT_VERSION = 1
HEADER_UNITS = "m"
HEADER_FRAME = "world z-up"
HEADER_TIME = "s"


def header(metadata: dict | None = None) -> dict:
    """The header object of a new file."""
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "units": HEADER_UNITS,
        "frame": HEADER_FRAME,
        "time": HEADER_TIME,
        "metadata": dict(metadata or {}),
    }


def _hand_record(h: HandFrame) -> dict:
    return {
        "side": h.side,
        "id": h.hand_id,
        "palm_position": h.palm_position.tolist(),
        "palm_normal": h.palm_normal.tolist(),
        "palm_direction": h.palm_direction.tolist(),
        "palm_velocity": h.palm_velocity.tolist(),
        "joints": h.joints.tolist(),
        "carp": None if h.carp is None else h.carp.tolist(),
        "bases": None if h.bases is None else h.bases.tolist(),
        "grab_strength": h.grab_strength,
        "pinch_strength": h.pinch_strength,
        "extended": None if h.extended is None else list(h.extended),
        "confidence": h.confidence,
    }


def frame_record(frame: Frame) -> dict:
    """One frame as the JSON object of a frame line."""
    return {"t": frame.timestamp, "id": frame.frame_id, "hands": [_hand_record(h) for h in frame.hands]}


def _optional(rec: dict, key: str):
    v = rec.get(key)
    return None if v is None else number(v, key)


_HAND_KEYS = ("side", "id", "palm_position", "palm_normal", "palm_direction", "joints")


def _parse_hand(rec) -> HandFrame:
    if not isinstance(rec, dict):
        raise FrameError("malformed", f"a hand must be an object, got {show(rec)}")
    for key in _HAND_KEYS:
        if key not in rec:
            raise FrameError("malformed", f"hand lacks {key!r}")
    side = rec["side"]
    if side not in ("right", "left"):
        raise FrameError("bad_side", f"hand side must be 'right' or 'left', got {show(side)}")
    ext = rec.get("extended")
    if ext is not None:
        if not isinstance(ext, list) or len(ext) != 5 or any(type(e) is not bool for e in ext):
            raise FrameError("bad_shape", f"extended must be 5 booleans, got {show(ext)}")
        ext = tuple(ext)
    vel = rec.get("palm_velocity")
    carp = rec.get("carp")
    bases = rec.get("bases")
    conf = rec.get("confidence")
    return HandFrame(
        side=side,
        hand_id=integer(rec["id"], "hand id"),
        palm_position=floats(rec["palm_position"], (3,), "palm_position"),
        palm_normal=floats(rec["palm_normal"], (3,), "palm_normal"),
        palm_direction=floats(rec["palm_direction"], (3,), "palm_direction"),
        palm_velocity=(0.0, 0.0, 0.0) if vel is None else floats(vel, (3,), "palm_velocity"),
        joints=floats(rec["joints"], (5, 4, 3), "joints"),
        carp=None if carp is None else floats(carp, (5, 3), "carp"),
        bases=None if bases is None else floats(bases, (5, 4, 3, 3), "bases"),
        grab_strength=_optional(rec, "grab_strength"),
        pinch_strength=_optional(rec, "pinch_strength"),
        extended=ext,
        confidence=1.0 if conf is None else number(conf, "confidence"),
    )


def parse_record(obj) -> tuple[Frame, tuple[FrameError, ...]]:
    """A decoded frame line -> ``(Frame, hand_errors)``; raises :class:`FrameError` (same rules as v6)."""
    if not isinstance(obj, dict):
        raise FrameError("malformed", f"a frame line must be an object, got {show(obj)}")
    if "t" not in obj or "hands" not in obj:
        raise FrameError("malformed", "frame line lacks 't' or 'hands'")
    t = obj["t"]
    if type(t) is bool or not isinstance(t, (int, float)):
        raise FrameError("malformed", f"'t' must be a number, got {show(t)}")
    t = number(t, "t")
    fid = obj.get("id", 0)
    fid = 0 if fid is None else integer(fid, "frame id", "malformed")
    hands = obj["hands"]
    if not isinstance(hands, list):
        raise FrameError("malformed", f"'hands' must be a list, got {show(hands)}")
    kept: list[HandFrame] = []
    errors: list[FrameError] = []
    for rec in hands:
        try:
            h = _parse_hand(rec)
            if any(k.side == h.side for k in kept):
                raise FrameError("bad_side", f"a second {h.side} hand (id {h.hand_id}) in one frame")
            kept.append(h)
        except FrameError as exc:
            errors.append(exc)
    return Frame(timestamp=t, frame_id=fid, hands=tuple(kept)), tuple(errors)


def parse_line(line: str) -> tuple[Frame, tuple[FrameError, ...]]:
    """One text line of the format -> ``(Frame, hand_errors)``; a broken line is ``malformed``."""
    try:
        obj = json.loads(line)
    except (ValueError, RecursionError) as exc:
        raise FrameError("malformed", f"frame line is not JSON ({str(exc)[:60]})") from None
    return parse_record(obj)


def check_header(path, line: str) -> dict:
    """Validate the header line; returns its ``metadata``. Raises :class:`InputError`."""
    try:
        head = json.loads(line)
    except (ValueError, RecursionError):
        raise InputError(f"{path}: vgrasp recording header is not JSON (truncated?)") from None
    if not isinstance(head, dict) or head.get("format") != FORMAT_NAME:
        raise InputError(f"{path}: not a vgrasp recording (header format {show(head)})")
    version = head.get("version")
    if type(version) is not int or not 1 <= version <= FORMAT_VERSION:
        raise InputError(f"{path}: vgrasp recording version {show(version)} not supported (1..{FORMAT_VERSION})")
    if head.get("units") != HEADER_UNITS or head.get("frame") != HEADER_FRAME:
        raise InputError(
            f"{path}: vgrasp recording must be in units {HEADER_UNITS!r}, frame {HEADER_FRAME!r}, "
            f"got {show(head.get('units'))}, {show(head.get('frame'))}"
        )
    meta = head.get("metadata") or {}
    if not isinstance(meta, dict):
        raise InputError(f"{path}: vgrasp recording metadata must be an object, got {show(meta)}")
    return meta


def is_header(line: str) -> bool:
    """Whether a text line is (the start of) this format's header."""
    try:
        head = json.loads(line)
    except (ValueError, RecursionError):
        return False
    return isinstance(head, dict) and head.get("format") == FORMAT_NAME


class RecordingWriter:
    """Write frames to a file in the own format, one flushed line per frame.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten). Its folder must exist.
    metadata : dict, optional
        JSON-serialisable metadata stored in the header (source, device, operator, ...).
    fsync : bool
        Also ``os.fsync`` after each frame (survives power loss, not only a killed process;
        costs a disk sync per frame). Default False: a flush already survives a kill.

    Use as a context manager; :attr:`frames` counts the frames written.
    """

    def __init__(self, path, metadata: dict | None = None, *, fsync: bool = False):
        self.path = Path(path)
        try:
            head = json.dumps(header(metadata), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"metadata must be JSON-serialisable, got {show(metadata)}: {exc}") from None
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path}: folder {self.path.parent} does not exist")
        try:
            self._file = open(self.path, "w", encoding="utf-8", newline="\n")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write ({exc.strerror})") from None
        self._fsync = fsync
        self.frames = 0
        self._write_line(head)

    def _write_line(self, line: str) -> None:
        self._file.write(line + "\n")
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def write(self, frame: Frame) -> None:
        """Append one frame (flushed before returning)."""
        if not isinstance(frame, Frame):
            raise TypeError(f"write() takes a Frame, got {type(frame).__name__}")
        self._write_line(json.dumps(frame_record(frame), separators=(",", ":"), allow_nan=False))
        self.frames += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "RecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
