"""Agreement of rule verdicts with the physics ground truth: confusion counts, precision, recall, F1.

"Positive" = grasped: the rules accept (verdict) / the object stayed in the hand (physics).
Conventions for empty denominators (documented in docs/tuning.md): precision = 0 when the rules
accept nothing, recall = 0 when physics holds nothing, F1 = 0 when precision + recall = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Agreement:
    """Per-setting metrics (arrays of shape (S,), or scalars for one setting)."""

    tp: np.ndarray
    fp: np.ndarray
    fn: np.ndarray
    tn: np.ndarray

    @property
    def n(self) -> np.ndarray:
        return self.tp + self.fp + self.fn + self.tn

    @property
    def precision(self) -> np.ndarray:
        d = self.tp + self.fp
        return np.where(d > 0, self.tp / np.maximum(d, 1), 0.0)

    @property
    def recall(self) -> np.ndarray:
        d = self.tp + self.fn
        return np.where(d > 0, self.tp / np.maximum(d, 1), 0.0)

    @property
    def f1(self) -> np.ndarray:
        p, r = self.precision, self.recall
        return np.where(p + r > 0, 2 * p * r / np.where(p + r > 0, p + r, 1.0), 0.0)

    @property
    def accuracy(self) -> np.ndarray:
        n = self.n
        return np.where(n > 0, (self.tp + self.tn) / np.maximum(n, 1), 0.0)


def agreement(verdicts: np.ndarray, truth: np.ndarray) -> Agreement:
    """Confusion counts of verdicts (C, S) (or (C,)) against physics truth (C,) bool."""
    v = np.asarray(verdicts, dtype=bool)
    t = np.asarray(truth, dtype=bool)
    if v.ndim == 1:
        v = v[:, None]
    if v.shape[0] != t.shape[0]:
        raise ValueError(f"verdicts have {v.shape[0]} candidates, truth {t.shape[0]}")
    tt = t[:, None]
    return Agreement(tp=(v & tt).sum(0), fp=(v & ~tt).sum(0), fn=(~v & tt).sum(0), tn=(~v & ~tt).sum(0))


def best_setting(a: Agreement) -> int:
    """Index of the best setting: highest F1, then highest accuracy, then the first in grid order."""
    f1, acc = np.round(a.f1, 12), np.round(a.accuracy, 12)
    order = np.lexsort((np.arange(len(f1)), -acc, -f1))
    return int(order[0])


__all__ = ["Agreement", "agreement", "best_setting"]
