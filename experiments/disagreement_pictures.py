"""Pictures of grasps that the shipped default rules and the physics ground truth disagree on.

    python experiments/disagreement_pictures.py RUN_DIR [--sweep CONFIG.toml] [--cases OBJECT#I ...]
                                                [--physics-mu material|0.3|0.6|1.0] [--out PNG]

RUN_DIR is a finished ``vgrasp sweep --out`` folder of the sweep ``--sweep`` (default
``experiments/sweeps/study_pads_soft.toml``). Each case is a candidate the default (``GraspConfig()``)
gets wrong at the chosen physics μ (``experiments/default_errors.py`` lists them with ``--rows``): a
false positive (the rules accept, physics drops it) or a false negative (the rules refuse, physics
holds it). Each is run again through the ground truth exactly as the sweep ran it — the sweep's
hand, candidate config, protocol and seed — with the grasp renderer of ``vgrasp render grasps``
watching (:class:`vgrasp.render.grasps.GraspObserver`: contact points red, the object's outward
normals green); the rerun's outcome must equal the recorded one (else a one-line error, exit 2).
One row per case: the grasp settled on the hand once its support is gone, and the end of the run
(after the shakes when it held, after the drop check when it fell), with what the rules said and
what physics did (docs/tuning.md, "Where the default is wrong").
"""
from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

import numpy as np

from default_errors import TURN_DEG, classify
from run_records import friction_label, judged, missing, read_records
from vgrasp.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SWEEP = ROOT / "experiments" / "sweeps" / "study_pads_soft.toml"
#: The cases of docs/tuning.md's picture (the soft pad study at the materials' μ): a thumb–index pinch
#: of the mug and a four-finger grasp of the cylinder that the rules accept and that turn out of the
#: hand, and two grasps the rules refuse on Rule 3 that physics holds.
DEFAULT_CASES = ("mug#26", "cylinder#5", "gun#14", "sphere#19")
#: Picture size per view (pixels) and the rows of overlay text the renderer writes at the top (cut off
#: here: the figure's own captions say it).
VIEW_SIZE = (640, 480)
TEXT_ROWS_PX = 90
#: Margin (pixels) kept around the hand and object when the views are cropped.
CROP_MARGIN_PX = 12
#: A pad finger whose links together press more than this times its pad's force at the end of the
#: squeeze is jammed (docs/tuning.md's 3×: bones that start inside the object push it by penetration).
JAM_RATIO = 3.0
#: Figure width and height per case (inches), and the caption's line length (characters).
FIG_WIDTH_IN = 9.0
ROW_HEIGHT_IN = 4.2
CAPTION_CHARS = 125
#: A rerun's largest rotation may differ from the record's by this much (degrees; both are rounded).
ROTATION_AGREEMENT_DEG = 1e-3


class _Frames:
    """A picture sink that keeps each picture with the observer's step count."""

    def __init__(self):
        self.observer = None
        self.pictures: list[tuple[int, np.ndarray]] = []
        self.frames = 0
        self.size = None

    def write(self, image_rgb) -> None:
        self.pictures.append((self.observer.n, np.asarray(image_rgb)))
        self.frames += 1


def parse_case(text: str) -> tuple[str, int]:
    name, sep, index = text.partition("#")
    if not sep or not name or not index.isdigit():
        raise InputError(f"a case is OBJECT#INDEX (e.g. mug#26), got {text!r}")
    return name, int(index)


def render_case(pipe, row: dict, label: str, recorded: dict) -> dict:
    """Run one candidate through the truth with a renderer watching; the two views and the outcome."""
    from vgrasp.render.grasps import GraspObserver
    from vgrasp.render.stereo import StereoConfig

    obj = pipe.object(row["object"])
    cand = obj.generator.candidate(row["index"])
    world = pipe.world
    lo, hi = obj.geometry.bounds
    sink = _Frames()
    cfg = StereoConfig(width=VIEW_SIZE[0], height=VIEW_SIZE[1])
    mu = obj.physics_friction(label)
    obs = GraspObserver(world, sink, cand, f"{row['object']} {row['index']}", every=1, stereo=False, config=cfg,
                        overlays=True, radius_m=float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)) / 2))
    sink.observer = obs
    with world.sim.observe(obs):
        res = world.run(obj.spec, cand, mu, obj.generator.synergy)
    if (res.stable != recorded["stable"] or res.failed_phase != recorded["failed_phase"]
            or abs(res.max_rotation_deg - recorded["max_rotation_deg"]) > ROTATION_AGREEMENT_DEG):
        raise InputError(f"{row['object']}#{row['index']}: the rerun gives {res.failed_phase or 'stable'} "
                         f"(turned {res.max_rotation_deg:.2f}°), the run recorded {recorded['failed_phase'] or 'stable'} "
                         f"(turned {recorded['max_rotation_deg']:.2f}°): is --sweep the run's config?")
    settled = next(img for n, img in sink.pictures if n == obs.n_settle)
    return {"settled": settled, "end": sink.pictures[-1][1], "truth": res}


def crop_box(images) -> tuple[int, int, int, int]:
    """(top, bottom, left, right) around everything that is not background below the text rows, over
    all ``images`` (one framing per case)."""
    masks = [np.any(np.abs(img[TEXT_ROWS_PX:].astype(int) - img[-1, 0].astype(int)) > 8, axis=2) for img in images]
    m = np.logical_or.reduce(masks)
    rows, cols = np.nonzero(m.any(axis=1))[0], np.nonzero(m.any(axis=0))[0]
    h, w = images[0].shape[:2]
    return (max(TEXT_ROWS_PX, TEXT_ROWS_PX + rows[0] - CROP_MARGIN_PX), min(h, TEXT_ROWS_PX + rows[-1] + CROP_MARGIN_PX),
            max(0, cols[0] - CROP_MARGIN_PX), min(w, cols[-1] + CROP_MARGIN_PX))


def rules_text(row: dict, record: dict) -> str:
    names, forces = record["contacts"]["fingers"], record["contacts"]["forces"]
    fingers = " + ".join(names)
    resting = [n for n, f in zip(names, forces) if f == 0.0]
    rest = f" ({', '.join(resting)} resting: no fingertip contact, 0 N)" if resting else ""
    if row["accepted"]:
        return (f"rules accept {fingers}: widest pair {row['widest_deg']:.0f}° > θ_crit {row['theta_crit_deg']:.0f}°, "
                f"friction sum {row['rules_margin']:.2f}× the weight{rest}")
    if row["refused"] == "rule3":
        return f"rules refuse {fingers}: Rule 3, friction sum {row['rules_margin']:.2f}× the weight{rest}"
    if row["refused"] == "rule2":
        return (f"rules refuse {fingers}: Rule 2, widest pair {row['widest_deg']:.0f}° vs θ_crit "
                f"{row['theta_crit_deg']:.0f}°{rest}")
    return f"rules refuse {fingers}: Rule 1{rest}"


def physics_text(row: dict, truth) -> str:
    pads = ", ".join(f"{f} {n:.1f} N" for f, n in zip(truth.pad_fingers, truth.pad_forces_n)) or "none"
    total = dict(zip(truth.fingers, truth.finger_forces_n))
    jam = [f"{f} {total[f]:.0f} N" for f, n in zip(truth.pad_fingers, truth.pad_forces_n)
           if total.get(f, 0.0) > JAM_RATIO * n]
    jammed = f"; with all their links {', '.join(jam)} (jammed bones)" if jam else ""
    squeeze = f"Physics presses the pads {pads} at the end of the squeeze{jammed}"
    moved = f"moved {1000 * truth.max_displacement_m:.1f} mm, turned {truth.max_rotation_deg:.1f}°"
    if truth.stable:
        return f"{squeeze}. It holds: {moved}"
    off = "" if row["offset_mm"] is None else f" (centre of mass {row['offset_mm']:.0f} mm off the pinch axis)"
    how = "dropped" if truth.dropped else "slipped beyond the 1 cm tolerance"
    return f"{squeeze}. It fails in the {truth.failed_phase}: {moved}{off}, {how}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, help="a finished `vgrasp sweep --out` folder")
    ap.add_argument("--sweep", type=Path, default=DEFAULT_SWEEP, help="the run's sweep TOML (default: %(default)s)")
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES), metavar="OBJECT#I",
                    help="candidates the default gets wrong (default: %(default)s)")
    ap.add_argument("--physics-mu", default="material", help="the truth's μ label (default: the material's)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "disagreements.png")
    a = ap.parse_args(argv)
    if missing(a.run_dir, "disagreement_pictures"):
        return 2
    try:
        return _main(a)
    except InputError as exc:
        print(f"disagreement_pictures: {exc}", file=sys.stderr)
        return 2


def _main(a) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vgrasp.sweep import load_sweep_config, setup_pipeline

    label = friction_label(a.physics_mu)
    cases = [parse_case(c) for c in a.cases]
    rows = {(r["object"], r["index"]): r for r in classify(a.run_dir, label)}
    records = {(r["object"], r["index"]): r for r in judged(read_records(a.run_dir), label)}
    for case in cases:
        r = rows.get(case)
        if r is None:
            raise InputError(f"{case[0]}#{case[1]}: not among the run's judged candidates")
        if r["accepted"] == r["stable"]:
            raise InputError(f"{case[0]}#{case[1]}: the default and physics agree on it "
                             f"({'accepted and held' if r['stable'] else 'refused and dropped'})")
    pipe = setup_pipeline(load_sweep_config(a.sweep).setup())
    try:
        shots = [render_case(pipe, rows[c], label, records[c]["truth"][label]) for c in cases]
    finally:
        pipe.close()
    fig = plt.figure(figsize=(FIG_WIDTH_IN, ROW_HEIGHT_IN * len(cases)))
    for k, ((name, index), shot) in enumerate(zip(cases, shots)):
        row = rows[(name, index)]
        y0 = 1.0 - (k + 1) / len(cases)  # the row's bottom, figure fraction
        h = 1.0 / len(cases)
        kind = "false positive" if row["accepted"] else "false negative"
        fig.text(0.02, y0 + 0.97 * h, f"{name} #{index} — {kind}", fontsize=11, weight="bold", va="top")
        caption = textwrap.fill(f"{rules_text(row, records[(name, index)])}. {physics_text(row, shot['truth'])}.", CAPTION_CHARS)
        fig.text(0.02, y0 + 0.91 * h, caption, fontsize=8, va="top")
        top, bottom, left, right = crop_box([shot["settled"], shot["end"]])
        end = "end: held after the shakes" if shot["truth"].stable else "end: after the drop check"
        for j, (img, title) in enumerate(((shot["settled"], "settled, support removed"), (shot["end"], end))):
            axis = fig.add_axes((0.02 + 0.49 * j, y0 + 0.02 * h, 0.47, 0.62 * h))
            axis.imshow(img[top:bottom, left:right])
            axis.set_title(title, fontsize=8)
            axis.set_axis_off()
    a.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.out, dpi=110)
    for (name, index), shot in zip(cases, shots):
        row = rows[(name, index)]
        print(f"{name}#{index}: {rules_text(row, records[(name, index)])}. {physics_text(row, shot['truth'])}.")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
