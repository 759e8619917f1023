"""How far can rules on contacts alone get against the physics ground truth? Four extensions of the
sweep's grid and two static equilibria, each judged like the grid's pooled best (the best setting's
F1 per physics-μ group).

    python experiments/rule_ceiling.py RUN_DIR [--config experiments/sweeps/study_pads_soft.toml]
                                        [--ceiling F1] [--plot PNG]

RUN_DIR is a ``vgrasp sweep --out`` folder of that config (its ``candidates.jsonl``). Printed per
physics-μ group (docs/tuning.md, "What rules on contacts reach"):

* ``grid`` — the sweep's own grid (the number in its ``summary.json``);
* ``grid × protocol loads`` — every setting must also resist each load the truth applies (gravity,
  then gravity ∓ m·a of each shake along ±x, ±y, ±z; :func:`rule_families.protocol_loads`);
* ``grid, μ as a ratio`` — the rules' μ a multiple (0.5–2) of each candidate's physics μ instead of
  one absolute value for every material;
* ``torque grid`` — the default rules with the scalar torque rule on, over θ, finger force, the
  rules' μ (the physics μ or 0.4–0.6), the pad radius a and the swing allowance (240 settings, the
  library's :func:`~vgrasp.rules.evaluate` per candidate);
* ``static equilibrium`` — the truth's own premise as a linear feasibility problem (a model of this
  experiment, not a library rule): every pad presses exactly the finger force along its inward
  normal with friction inside its cone and soft-finger torsion (2/3)·μ·N·a; every resting contact
  (force 0) and the palm push back as rigid supports with any normal force; can they balance the
  weight at the contacts' current positions?
* ``static equilibrium, pads 0–2×`` — the same with each pad's normal force free between 0 and
  twice the finger force: a hand that shares the load among its pads.

``--plot PNG`` draws the table as grouped bars, with ``--ceiling`` (the F1 a deterministic rule
could reach against the truth, from ``truth_repeatability.py``) as a line over the materials' μ
group (docs/img/rule_ceiling.png).
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from rule_families import protocol_loads
from run_records import F1_TARGET, judged, missing, object_coms, outcome_name, read_records, squeeze_of
from vgrasp.config import PAD_CONTACT_RADIUS_M, SOFT_FINGER_FACTOR, GraspConfig
from vgrasp.geometry.closure import primitive_wrenches
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import CandidateBatch, ObjectProps, SettingsGrid, evaluate, evaluate_settings
from vgrasp.sweep import load_sweep_config
from vgrasp.units import GRAVITY
from vgrasp.validate.metrics import agreement
from vgrasp.validate.physics_truth import TruthProtocol

RATIOS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0)
TORQUE_AXES = {"angle_deg": (30.0, 50.0, 60.0, 70.0, 80.0), "finger_force": (2.0, 5.0),
               "friction": (None, 0.4, 0.5, 0.6), "torque_pad_radius_m": (0.005, 0.01, 0.015),
               "torque_swing_m": (0.0, 0.01)}
CONE_EDGES = 8


def best(pred: np.ndarray, truth: np.ndarray) -> tuple[float, int]:
    """(best F1, its column) of (C, S) verdicts."""
    a = agreement(pred, truth)
    i = int(np.nanargmax(a.f1))
    return float(a.f1[i]), i


def static_equilibrium(points, normals, forces, friction, load, com, pad_force, spread=(1.0, 1.0)) -> bool:
    """Feasibility of the truth's premise at the contacts' current positions (module docstring).

    ``spread`` (lo, hi): each pad's normal force may lie anywhere in [lo, hi] × ``pad_force`` instead
    of exactly at it (``(1, 1)``, the truth's premise; ``(0, 2)`` lets the pads share the load as a
    hand that regulates its forces would)."""
    lo, hi = spread
    if not 0 <= lo <= hi:
        raise ValueError(f"spread must be (lo, hi) with 0 <= lo <= hi, got {spread}")
    p = np.asarray(points, float).reshape(-1, 3)
    n_out = np.asarray(normals, float).reshape(-1, 3)
    f = np.asarray(forces, float)
    if len(p) == 0:
        return False
    pad = ~(f == 0.0)
    fp = np.where(np.isnan(f), pad_force, f)
    # every contact's friction-cone edge wrenches (a unit of weight on an edge is a unit of normal
    # force with friction inside the pyramid), one torque scale (the largest lever arm) for all; the
    # resting contacts and the palm are rigid supports (free non-negative weights); a pad's edge
    # weights sum to its normal force, which is fixed (or bounded by ``spread``), and it adds a
    # torsion moment up to γ·N about its normal, γ = (2/3)·a·μ
    g = primitive_wrenches(p, n_out, friction, com, CONE_EDGES)
    scale = max(float(np.linalg.norm(p - com, axis=1).max()), 1e-6)
    pads = np.nonzero(pad)[0]
    gamma = SOFT_FINGER_FACTOR * PAD_CONTACT_RADIUS_M * friction
    cols = [g]
    for i in pads:
        t = np.concatenate([np.zeros(3), -n_out[i] / scale])[:, None]
        cols.append(np.concatenate([t, -t], axis=1))
    a_eq = np.concatenate(cols, axis=1)
    nv = a_eq.shape[1]
    a_ub, b_ub = [], []
    for j, i in enumerate(pads):
        row = np.zeros(nv)
        row[i * CONE_EDGES:(i + 1) * CONE_EDGES] = 1.0
        a_ub += [row, -row]
        b_ub += [hi * fp[i], -lo * fp[i]]
        tors = np.zeros(nv)
        tors[len(p) * CONE_EDGES + 2 * j: len(p) * CONE_EDGES + 2 * j + 2] = 1.0
        tors[i * CONE_EDGES:(i + 1) * CONE_EDGES] = -gamma
        a_ub.append(tors)
        b_ub.append(0.0)
    b_eq = -np.concatenate([np.asarray(load, float), np.zeros(3)])
    res = linprog(np.zeros(nv), A_ub=np.array(a_ub) if a_ub else None, b_ub=np.array(b_ub) if b_ub else None,
                  A_eq=a_eq, b_eq=b_eq, bounds=[(0, None)] * nv, method="highs")
    return res.status == 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--config", type=Path, default=Path(__file__).parent / "sweeps" / "study_pads_soft.toml")
    ap.add_argument("--ceiling", type=float, help="the truth's F1 ceiling at the materials' μ, drawn on --plot")
    ap.add_argument("--plot", type=Path, help="write the grouped bar chart here (PNG)")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "rule_ceiling"):
        return 2
    cfg = load_sweep_config(a.config)
    recs = judged(read_records(a.run_dir))
    fcs = [finger_contacts_from_dict(r["contacts"]) for r in recs]
    coms = {n: np.asarray(c) for n, c in object_coms(r["object"] for r in recs).items()}
    grid = cfg.grid.settings()
    weight = np.array([[0.0, 0.0, -r["mass"] * GRAVITY] for r in recs])
    centres = np.array([coms[r["object"]] for r in recs]).reshape(-1, 3)  # the torque rule's moment centre
    batch = CandidateBatch.from_finger_contacts(fcs, weight, centres)
    plain = evaluate_settings(batch, grid, cfg.grid.collinear_area).grasped
    loads = [protocol_loads(r["mass"], TruthProtocol()) for r in recs]
    with_loads = plain.copy()
    for k in range(1, len(loads[0])):
        b = CandidateBatch.from_finger_contacts(fcs, np.array([ld[k] for ld in loads]), centres)
        with_loads &= evaluate_settings(b, grid, cfg.grid.collinear_area).grasped
    ratio_grid = SettingsGrid.product(cfg.grid.angle_deg, cfg.grid.pairing, RATIOS, cfg.grid.finger_force,
                                      cfg.grid.angle_mode)
    labels = list(recs[0]["truth"])
    print(f"{len(recs)} candidates of {a.run_dir}; best F1 per physics-μ group")
    print(f"{'family':36s} " + " ".join(f"{lb:>9s}" for lb in labels))
    rows: dict[str, list[str]] = {k: [] for k in ("grid", "grid × protocol loads", "grid, μ as a ratio",
                                                  "torque grid", "static equilibrium",
                                                  "static equilibrium, pads 0–2×")}
    for label in labels:
        truth = np.array([r["truth"][label]["stable"] for r in recs], dtype=bool)
        mus = np.array([r["truth"][label]["friction"] for r in recs])
        rows["grid"].append(best(plain, truth)[0])
        rows["grid × protocol loads"].append(best(with_loads, truth)[0])
        by_ratio = np.zeros((len(recs), len(ratio_grid)), bool)
        for mu in sorted(set(mus.tolist())):
            sel = np.nonzero(mus == mu)[0]
            sub = batch.subset(sel)
            g = SettingsGrid(ratio_grid.angle_deg, ratio_grid.opposition, ratio_grid.friction * mu,
                             ratio_grid.finger_force, ratio_grid.by_friction, ratio_grid.widest_friction)
            by_ratio[sel] = evaluate_settings(sub, g, cfg.grid.collinear_area).grasped
        rows["grid, μ as a ratio"].append(best(by_ratio, truth)[0])
        cols = []
        for vals in itertools.product(*TORQUE_AXES.values()):
            s = dict(zip(TORQUE_AXES, vals))
            rule_mu = s.pop("friction")
            c = GraspConfig(torque=True, **s)
            cols.append([evaluate(fc, ObjectProps(r["mass"], friction=mu if rule_mu is None else rule_mu,
                                                  material=r["material"], com=tuple(coms[r["object"]].tolist())),
                                  c).grasped for fc, r, mu in zip(fcs, recs, mus)])
        rows["torque grid"].append(best(np.array(cols, dtype=bool).T, truth)[0])
        for family, spread in (("static equilibrium", (1.0, 1.0)), ("static equilibrium, pads 0–2×", (0.0, 2.0))):
            eq = []
            for r, mu in zip(recs, mus):
                c = r["contacts"]
                pts, nrm = list(c["points"]), list(c["normals"])
                frc = [math.nan if v is None else v for v in c["forces"]]
                if c["palm"]:
                    pts.append(c["palm"]["point"])
                    nrm.append(c["palm"]["normal"])
                    frc.append(0.0)
                # the pads press what this outcome's physics pressed (the protocol's squeeze unless
                # the sweep put another on its grid)
                eq.append(len(c["fingers"]) >= 2 and static_equilibrium(
                    pts, nrm, frc, mu, (0.0, 0.0, -r["mass"] * GRAVITY), coms[r["object"]],
                    squeeze_of(r["truth"][label], cfg.protocol.squeeze_n), spread))
            am = agreement(np.array(eq, dtype=bool)[:, None], truth)
            rows[family].append(float(am.f1[0]))
            rows.setdefault(f"{family} P / R", []).append(f"{am.precision[0]:.2f}/{am.recall[0]:.2f}")
    for k, v in rows.items():
        print(f"{k:36s} " + " ".join(f"{x:>9.3f}" if isinstance(x, float) else f"{x:>9s}" for x in v))
    if a.plot:
        plot(a.plot, labels, {k: v for k, v in rows.items() if all(isinstance(x, float) for x in v)}, a.ceiling)
    return 0


def plot(path: Path, labels: list[str], rows: dict[str, list[float]], ceiling: float | None) -> None:
    """Grouped bars: the best F1 of each family per physics-μ group, the target 0.9 and the ceiling."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [outcome_name(lb) for lb in labels]
    order = sorted(range(len(labels)), key=lambda i: (labels[i] != "material", labels[i]))
    fig, ax = plt.subplots(figsize=(8, 4.2), dpi=110)
    width = 0.8 / len(rows)
    for j, (fam, vals) in enumerate(rows.items()):
        xs = [k + (j - (len(rows) - 1) / 2) * width for k in range(len(order))]
        ax.bar(xs, [vals[i] for i in order], width, label=fam)
    ax.axhline(F1_TARGET, color="k", lw=0.8, ls=":", label=f"target {F1_TARGET:g}")
    if ceiling is not None:
        ax.plot([-0.45, 0.45], [ceiling, ceiling], color="crimson", lw=2,
                label=f"truth's repeatability ceiling ({ceiling:.3f})")
    ax.set_xticks(range(len(order)), [names[i] for i in order])
    ax.set_ylabel("best F1 against the physics truth")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, frameon=False)
    ax.set_title("What rules on contacts reach (soft-pad study, 311 candidates)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
