"""Leap Motion input: one validated frame type (:mod:`vgrasp.leap.frame`) from every source."""
from .frame import DROP_REASONS, Frame, FrameError, HandFrame

__all__ = ["DROP_REASONS", "Frame", "FrameError", "HandFrame"]
