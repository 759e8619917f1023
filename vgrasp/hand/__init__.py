"""Kinematics only (no PyBullet): the hand model, calibration, URDF writing."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from .calibrate import CalibrationReport, calibrate, group_hands
from .model import ANGLES, HandModel

#: Shipped hand models (``hands/`` at the project root).
HANDS_DIR = Path(__file__).resolve().parents[2] / "hands"


def default_hand(side: str = "right") -> HandModel:
    """The shipped default model of a side (``hands/default-<side>.json``), read once per process.

    A :class:`HandModel` is immutable (frozen, read-only arrays), so every caller can share it.
    """
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return _load_default(side)


@lru_cache(maxsize=2)
def _load_default(side: str) -> HandModel:
    return HandModel.load(HANDS_DIR / f"default-{side}.json")


__all__ = ["ANGLES", "HANDS_DIR", "CalibrationReport", "HandModel", "calibrate", "default_hand", "group_hands"]
