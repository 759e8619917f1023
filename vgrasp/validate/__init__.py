"""Validation of grasp rules against physics: the ground-truth protocol per grasp candidate.

See ``docs/tuning.md``.
"""
from .physics_truth import OBJECT_POSITION, TruthProtocol, TruthResult, TruthWorld

__all__ = ["OBJECT_POSITION", "TruthProtocol", "TruthResult", "TruthWorld"]
