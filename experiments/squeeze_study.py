"""What the physics squeeze changes: the soft-pad study with the pads pressing several forces.

    python experiments/squeeze_study.py RUN_DIR [--plot PNG]

RUN_DIR is a finished ``vgrasp sweep --out`` folder of a config with ``physics_squeeze``
(``experiments/sweeps/study_pads_soft_squeeze.toml``: 2.5, 5 and 10 N at every physics μ). Prints one
line per physics outcome (physics μ × squeeze; docs/tuning.md, "The squeeze on the grid"):

* the stable share, and the pads measured within ±20 % of the commanded force (docs/physics_truth.md);
* the pooled best F1 of the sweep's grid (its ``summary.json``) and the setting it picks;
* the shipped default's F1 (``GraspConfig()``, ``finger_force`` 5 N — what the engine judges with),
  and the default with its ``finger_force`` set to the squeeze the physics pressed with (the
  premise that the rules and the physics press alike).

``--plot PNG`` draws the F1 figures against the squeeze, one panel per physics μ
(docs/img/squeeze_study.png).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from run_records import F1_TARGET, judged, missing, object_coms, read_records
from vgrasp.config import GraspConfig
from vgrasp.geometry.fcl_contacts import finger_contacts_from_dict
from vgrasp.rules import ObjectProps, evaluate
from vgrasp.sweep import POOLED, SUMMARY_FILE, group_name
from vgrasp.validate.metrics import agreement
from vgrasp.validate.physics_truth import PAD_FORCE_TOLERANCE
from vgrasp.validate.pipeline import split_truth_label


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--plot", type=Path, help="write the F1-against-squeeze picture here (PNG)")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "squeeze_study"):
        return 2
    summary = json.loads((a.run_dir / SUMMARY_FILE).read_text())
    if not any("physical_squeeze" in info for info in summary["groups"].values()):
        print(f"squeeze_study: {a.run_dir}: the sweep has no physics_squeeze", file=sys.stderr)
        return 2
    recs = judged(read_records(a.run_dir))
    coms = object_coms(r["object"] for r in recs)
    fcs = [finger_contacts_from_dict(r["contacts"]) for r in recs]
    rows = []
    for key in recs[0]["truth"]:
        outcomes = [r["truth"][key] for r in recs]
        mu_label, _ = split_truth_label(key)
        info = summary["groups"][group_name(POOLED, key)]
        squeeze = float(info["physical_squeeze"])  # the sweep's own (its protocol's squeeze_n included)
        truth = np.array([o["stable"] for o in outcomes], dtype=bool)
        pads = np.array([f for o in outcomes for f in o.get("pad_forces_n", [])])
        within = float(np.mean(np.abs(pads - squeeze) <= PAD_FORCE_TOLERANCE * squeeze)) if len(pads) else float("nan")
        f1 = {}
        for name, force in (("default", GraspConfig().finger_force), ("matched", squeeze)):
            cfg = GraspConfig(finger_force=force)
            v = np.array([evaluate(fc, ObjectProps(r["mass"], friction=o["friction"], material=r["material"],
                                                   com=coms[r["object"]]), cfg).grasped
                          for fc, r, o in zip(fcs, recs, outcomes)])
            f1[name] = float(agreement(v[:, None], truth).f1[0])
        b = info["best"]
        rows.append({"mu": "material" if mu_label == "material" else float(mu_label), "squeeze": squeeze,
                     "stable": int(truth.sum()), "candidates": len(truth), "pads": len(pads), "within": within,
                     "best": b["f1"], "setting": f"{b['pairing']} {b['angle_deg']:g}° {b['angle_mode']}, "
                                                 f"μ {b['friction']:g}, {b['finger_force']:g} N",
                     **f1})
    rows.sort(key=lambda r: (r["mu"] != "material", r["mu"] if r["mu"] != "material" else 0, r["squeeze"]))
    print(f"{len(recs)} candidates of {a.run_dir}")
    print(f"{'physics μ':>10} {'squeeze':>8} {'stable':>8} {'pads ±20%':>10} {'best F1':>8} {'default':>8} "
          f"{'matched':>8}  best setting")
    for r in rows:
        mu = "material" if r["mu"] == "material" else f"{r['mu']:g}"
        print(f"{mu:>10} {r['squeeze']:>6g} N {r['stable']:>4}/{r['candidates']:<3} {r['within']:>10.3f} "
              f"{r['best']:>8.3f} {r['default']:>8.3f} {r['matched']:>8.3f}  {r['setting']}")
    if a.plot:
        plot(a.plot, rows)
    return 0


def plot(path: Path, rows: list[dict]) -> None:
    """One panel per physics μ: best, default and matched-force default F1 against the squeeze."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus = list(dict.fromkeys(r["mu"] for r in rows))
    fig, axes = plt.subplots(1, len(mus), figsize=(2.4 * len(mus) + 1, 3.2), dpi=110, sharey=True)
    for ax, mu in zip(np.atleast_1d(axes), mus):
        sel = [r for r in rows if r["mu"] == mu]
        x = [r["squeeze"] for r in sel]
        ax.plot(x, [r["best"] for r in sel], "o-", label="grid's best")
        ax.plot(x, [r["default"] for r in sel], "s--", label="default (5 N)")
        ax.plot(x, [r["matched"] for r in sel], "^:", label="default, finger force = squeeze")
        ax.axhline(F1_TARGET, color="k", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.minorticks_off()
        ax.set_title("materials' μ" if mu == "material" else f"μ {mu:g}", fontsize=9)
        ax.set_xlabel("physics squeeze per pad, N", fontsize=8)
    np.atleast_1d(axes)[0].set_ylabel("F1 against the physics truth")
    np.atleast_1d(axes)[0].set_ylim(0.4, 1.0)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("The squeeze on the grid (soft-pad study, 311 candidates)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
