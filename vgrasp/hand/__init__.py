"""Kinematics only (no PyBullet): the hand model, calibration, URDF writing."""
from __future__ import annotations

from pathlib import Path

from .calibrate import CalibrationReport, calibrate, group_hands
from .model import ANGLES, HandModel

#: Shipped hand models (``hands/`` at the project root).
HANDS_DIR = Path(__file__).resolve().parents[2] / "hands"


def default_hand(side: str = "right") -> HandModel:
    """The shipped default model of a side (``hands/default-<side>.json``)."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return HandModel.load(HANDS_DIR / f"default-{side}.json")


__all__ = ["ANGLES", "HANDS_DIR", "CalibrationReport", "HandModel", "calibrate", "default_hand", "group_hands"]
