"""Plots of grasp validation (matplotlib, Agg backend; files only, nothing shown).

* :func:`f1_heatmap` — F1 over θ × rule μ (one pairing and finger force).
* :func:`precision_recall` — every setting as a point in precision–recall space.
* :func:`grasp_picture` — an object mesh, the hand's capsules and the contact points with normals.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np


#: Points of the θ_crit(μ) curve on a heat map (a smooth line over the grid's μ range).
CRIT_CURVE_POINTS = 200


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def f1_heatmap(path, angles: Sequence[float], frictions: Sequence[float], f1: np.ndarray, title: str,
               physical_friction: float | None = None, best: tuple[int, int] | None = None,
               theta_crit=None) -> Path:
    """F1 (len(angles), len(frictions)) as a heat map; the physical μ drawn as a dashed line; a star on
    ``best`` (angle index, friction index) — pass the caller's chosen setting so the star and the printed
    best agree on ties (default: the first maximum). ``theta_crit``: a function of the rule μ giving
    Coulomb's threshold in degrees (:func:`vgrasp.config.friction_angle_deg`), drawn as a curve over
    the grid's μ range where it lies inside the grid's θ range, so the best θ shows against it."""
    plt = _plt()
    f1 = np.asarray(f1, dtype=float)
    fig, ax = plt.subplots(figsize=(5.2, 3.8), dpi=90)
    im = ax.imshow(f1, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis",
                   extent=(-0.5, len(frictions) - 0.5, -0.5, len(angles) - 0.5))
    ax.set_xticks(range(len(frictions)), [f"{m:g}" for m in frictions], rotation=45)
    ax.set_yticks(range(len(angles)), [f"{a:g}" for a in angles])
    ax.set_xlabel("rule friction μ")
    ax.set_ylabel("Rule 2 threshold θ (deg)")
    i, j = best if best is not None else np.unravel_index(int(np.argmax(f1)), f1.shape)
    ax.plot(j, i, marker="*", color="red", markersize=12)
    if physical_friction is not None and len(frictions) > 1:
        x = np.interp(physical_friction, frictions, np.arange(len(frictions)))
        ax.axvline(x, color="white", linestyle="--", linewidth=1)
    if theta_crit is not None and len(frictions) > 1 and len(angles) > 1:
        mu = np.linspace(min(frictions), max(frictions), CRIT_CURVE_POINTS)
        th = np.asarray(theta_crit(mu), dtype=float)
        inside = (th >= min(angles)) & (th <= max(angles))
        ax.plot(np.interp(mu, frictions, np.arange(len(frictions)))[inside],
                np.interp(th, angles, np.arange(len(angles)))[inside], color="white", linewidth=1.2,
                label="θ_crit(μ) = 180° − 2·atan μ")
        ax.legend(fontsize=7, loc="upper right", framealpha=0.6)
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="F1 vs physics")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p)
    plt.close(fig)
    return p


def precision_recall(path, precision: np.ndarray, recall: np.ndarray, labels: Sequence[str], title: str,
                     best: int | None = None) -> Path:
    """Settings as points (recall, precision), one colour per label (e.g. the pairing)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.6, 3.8), dpi=90)
    labels = np.asarray(labels)
    for lab in sorted(set(labels.tolist())):
        m = labels == lab
        ax.scatter(np.asarray(recall)[m], np.asarray(precision)[m], s=12, alpha=0.6, label=lab)
    if best is not None:
        ax.scatter([recall[best]], [precision[best]], marker="*", s=120, color="red", label="best F1")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p)
    plt.close(fig)
    return p


def grasp_picture(path, mesh_vertices: np.ndarray, mesh_faces: np.ndarray, segments: np.ndarray, radii: np.ndarray,
                  palm_corners: np.ndarray, points: np.ndarray, normals: np.ndarray, title: str,
                  normal_length: float = 0.02) -> Path:
    """One grasp in 3-D: the mesh (grey), bone axes (lines, width ~ radius), palm box edges, contact
    points (red) with their outward normals (arrows). Object frame, metres."""
    plt = _plt()
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(4.4, 4.0), dpi=90)
    ax = fig.add_subplot(projection="3d")
    tris = mesh_vertices[mesh_faces]
    ax.add_collection3d(Poly3DCollection(tris, facecolor=(0.7, 0.7, 0.75, 0.35), edgecolor=(0.4, 0.4, 0.45, 0.2),
                                         linewidth=0.2))
    for (a, b), r in zip(segments, radii):
        ax.plot(*np.stack([a, b]).T, color=(0.85, 0.55, 0.4), linewidth=max(1.0, r * 400))
    edges = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    for i, j in edges:
        ax.plot(*palm_corners[[i, j]].T, color=(0.6, 0.4, 0.3), linewidth=1)
    if len(points):
        ax.scatter(*np.asarray(points).T, color="red", s=18)
        ax.quiver(*np.asarray(points).T, *(np.asarray(normals) * normal_length).T, color="blue", linewidth=1)
    allp = np.concatenate([mesh_vertices, segments.reshape(-1, 3), palm_corners])
    c = (allp.max(0) + allp.min(0)) / 2
    h = (allp.max(0) - allp.min(0)).max() / 2
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_zlim(c[2] - h, c[2] + h)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p)
    plt.close(fig)
    return p


__all__ = ["f1_heatmap", "grasp_picture", "precision_recall"]
