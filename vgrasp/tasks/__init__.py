"""Tasks built on the hand, the rule engine and the arm: the shooting target (and, later, trials)."""
from .target import Shot, Target, add_target_board, shoot

__all__ = ["Target", "Shot", "add_target_board", "shoot"]
