"""Value comparison of frames (``Frame`` and ``HandFrame`` compare by identity, holding arrays)."""
from __future__ import annotations

import numpy as np

from .frame import Frame, HandFrame

_ARRAYS = ("palm_position", "palm_normal", "palm_direction", "palm_velocity", "joints", "carp", "bases")
_SCALARS = ("grab_strength", "pinch_strength", "confidence")


def hands_equal(a: HandFrame, b: HandFrame, atol: float = 0.0) -> bool:
    """Same side, id, flags and, within ``atol`` (SI units), every array and strength."""
    if (a.side, a.hand_id, a.extended) != (b.side, b.hand_id, b.extended):
        return False
    for name in _ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        if (x is None) != (y is None):
            return False
        if x is not None and (x.shape != y.shape or not np.allclose(x, y, rtol=0.0, atol=atol)):
            return False
    for name in _SCALARS:
        x, y = getattr(a, name), getattr(b, name)
        if (x is None) != (y is None) or (x is not None and abs(x - y) > atol):
            return False
    return True


def frames_equal(a: Frame, b: Frame, atol: float = 0.0) -> bool:
    """Same frame id, timestamps within ``atol`` s, and equal hands in the same order."""
    return (
        a.frame_id == b.frame_id
        and abs(a.timestamp - b.timestamp) <= atol
        and len(a.hands) == len(b.hands)
        and all(hands_equal(x, y, atol) for x, y in zip(a.hands, b.hands))
    )
