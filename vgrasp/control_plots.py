"""Plots for seed 000's control-mode study: the assessment index per mode (Fig 7 style) and a
gesture recognition-rate matrix (Table IV style). Matplotlib with the Agg backend; files only.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .assess import CRITERIA, Assessment

#: Row label for recognised labels outside the plotted set (Table IV's "others").
OTHERS = "others"
#: Figure size (inches) of both plots; a judgement call for a one-column figure.
FIGSIZE = (6.4, 4.2)
FIG_DPI = 120


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot_index(result: Assessment, out: str | Path, title: str | None = None) -> Path:
    """Fig 7 style: one line per criterion (its weighted share ``x_ij · w_j``) across the modes, plus
    the comprehensive index ``y_i`` as a thick line. Writes a PNG and returns its path."""
    plt = _pyplot()
    out = Path(out)
    x = np.arange(len(result.modes))
    crit = np.asarray(result.criteria, dtype=float)  # modes × 5
    w = np.asarray(result.weights, dtype=float)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=FIG_DPI)
    for j, name in enumerate(CRITERIA):
        ax.plot(x, crit[:, j] * w[j], marker="o", label=f"{name} (w={w[j]:.3f})")
    ax.plot(x, result.index, marker="s", linewidth=3, color="black", label="index y")
    ax.set_xticks(x, result.modes)
    ax.set_ylabel("weighted criterion / index")
    opts = result.options
    ax.set_title(title or f"assessment index (N={opts.normalise}, e={opts.error}, entropy={opts.entropy})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out


def recognition_rates(pairs: Iterable[tuple[str, str]], labels: Sequence[str] | None = None
                      ) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """Table IV matrix from (true, recognised) pairs.

    Returns ``(columns, rows, counts, rates)``: columns = true labels (``labels`` or those seen, in
    first-appearance order), rows = the same labels plus :data:`OTHERS`; ``rates[r, c]`` is the
    fraction of true ``c`` recognised as ``r`` (each column sums to 1 when it has samples).
    """
    pairs = [(str(t), str(r)) for t, r in pairs]
    if labels is None:
        cols: list[str] = []
        for t, _ in pairs:
            if t not in cols:
                cols.append(t)
    else:
        cols = list(labels)
    rows = cols + [OTHERS]
    counts = np.zeros((len(rows), len(cols)), dtype=int)
    for t, r in pairs:
        if t not in cols:
            continue
        counts[rows.index(r) if r in cols else len(cols), cols.index(t)] += 1
    totals = counts.sum(axis=0, keepdims=True)
    rates = np.divide(counts, totals, out=np.zeros(counts.shape), where=totals > 0)
    return cols, rows, counts, rates


def plot_confusion(pairs: Iterable[tuple[str, str]], out: str | Path, labels: Sequence[str] | None = None,
                   title: str = "gesture recognition rate") -> Path:
    """Table IV style heat map (columns = true gesture, rows = recognised) written as a PNG."""
    plt = _pyplot()
    out = Path(out)
    cols, rows, counts, rates = recognition_rates(pairs, labels)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=FIG_DPI)
    ax.imshow(rates, cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
    for r in range(len(rows)):
        for c in range(len(cols)):
            ax.text(c, r, f"{100 * rates[r, c]:.1f}%", ha="center", va="center",
                    color="white" if rates[r, c] > 0.5 else "black", fontsize="small")
    ax.set_xticks(range(len(cols)), cols)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel("true gesture")
    ax.set_ylabel("recognised")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
