"""Choose the FSM's threshold constants α, β (grab) and α_p, β_p (pinch) on the shared recordings.

For every recording and hand id, the FSM's latch for a gesture (on when the grab / pinch value drops
below α·s, off when it rises to ≥ β·s, s = that hand's scale length: the thumb metacarpal m or the index
finger length, ``--scale``) is compared frame by frame with the device's own flag (grabStrength /
pinchStrength on at ≥ 0.8, off below 0.5). Per gesture, the grid point maximising the worst per-recording
agreement wins (ties: the higher mean). The pinch value is eq 2's mean or the nearest tip (``--pinch``);
both options default to GraspConfig's.

Run:  python3 experiments/rules/choose_alpha_beta.py [--dir ../shared/leap-recordings] [--json] [--cv]
          [--scale m|index|middle|knuckles] [--pinch mean|nearest] [--step S]

``--cv``: leave-one-recording-out cross-validation — per held-out recording, the pair chosen the same way on
the other recordings, judged on the held-out one (docs/rules.md).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vgrasp.config import GraspConfig
from vgrasp.gestures.grab import device_latch, hand_tracks, value_latch_grid
from vgrasp.leap.playback import read_recording

DEFAULT_DIR = Path(__file__).resolve().parents[3] / "shared" / "leap-recordings"
#: The grid per value, in multiples of m: α from lo to hi, β from α to beta_max (step ``--step``). Eq 1 and
#: eq 2: open hands sit at g/m ≈ 1.9–4.3, closed ones at 0.8–1.8; the nearest tip: a pinch at 0.4–0.8·m,
#: open hands ≥ 1.1·m (docs/rules.md).
RANGES_M = {"grab": (1.0, 2.6, 3.0), "mean": (1.0, 2.6, 3.0), "nearest": (0.2, 1.6, 2.0)}
#: The index finger is 1.7–2.1·m long on the shared recordings: its grid (and step) is the m grid halved.
INDEX_OVER_M = 2.0
STEP_M = 0.02


def grid(step: float, value: str = "grab", scale: str = "m") -> tuple[np.ndarray, np.ndarray]:
    """The (α, β) pairs for a value (``"grab"``, or the pinch value ``"mean"`` / ``"nearest"``) and scale kind."""
    k = INDEX_OVER_M if scale == "index" else 1.0
    lo, hi, bmax = (x / k for x in RANGES_M[value])
    a = np.round(np.arange(lo, hi + 1e-9, step), 4)
    pairs = [(x, y) for x in a for y in np.round(np.arange(x, bmax + 1e-9, step), 4)]
    arr = np.array(pairs)
    return arr[:, 0], arr[:, 1]


def gesture_table(tracks_by_file: dict, gesture: str, alphas: np.ndarray, betas: np.ndarray, scale: str = "m",
                  pinch: str = "mean") -> dict[str, np.ndarray]:
    """``{file: (K,) agreement}`` of one gesture for the K (α, β) pairs."""
    out = {}
    for name, tracks in tracks_by_file.items():
        agree = np.zeros(len(alphas))
        n = 0
        for tr in tracks:
            values = tr.g_c if gesture == "grab" else tr.pinch_values(pinch)
            dev = device_latch(tr.grab if gesture == "grab" else tr.pinch)
            s = tr.scale("m" if scale in ("middle", "knuckles") else scale)
            fsm = value_latch_grid(values, alphas * s, betas * s)
            agree += (fsm == dev[None, :]).sum(axis=1)
            n += len(values)
        out[name] = agree / n
    return out


def whole_set(tracks_by_file: dict, gesture: str, alpha: float, beta: float, scale: str, pinch: str) -> float:
    """The agreement over every hand-frame of every recording (pooled, not per file) at one pair."""
    a, n = 0, 0
    for tracks in tracks_by_file.values():
        for tr in tracks:
            values = tr.g_c if gesture == "grab" else tr.pinch_values(pinch)
            s = tr.scale("m" if scale in ("middle", "knuckles") else scale)
            fsm = value_latch_grid(values, [alpha * s], [beta * s])[0]
            a += int((fsm == device_latch(tr.grab if gesture == "grab" else tr.pinch)).sum())
            n += len(values)
    return a / n


def choose(table: dict[str, np.ndarray]) -> int:
    per_file = np.stack(list(table.values()))  # (files, K)
    worst, mean = per_file.min(axis=0), per_file.mean(axis=0)
    order = np.lexsort((-mean, -worst))  # best worst first, then best mean
    return int(order[0])


def occurs(tracks_by_file: dict) -> dict[str, dict[str, bool]]:
    """``{gesture: {file: whether the device flags that gesture on some frame}}``."""
    return {g: {name: any(device_latch(tr.grab if g == "grab" else tr.pinch).any() for tr in trs)
                for name, trs in tracks_by_file.items()} for g in ("grab", "pinch")}


def leave_one_out(table: dict[str, np.ndarray], alphas: np.ndarray, betas: np.ndarray) -> list[dict]:
    """Leave-one-recording-out cross-validation of :func:`choose`: per held-out file, the pair chosen on the
    others and its agreement on the held-out file (and the best the held-out file alone could reach)."""
    folds = []
    for held in table:
        k = choose({n: v for n, v in table.items() if n != held})
        folds.append({"held_out": held, "alpha": float(alphas[k]), "beta": float(betas[k]),
                      "agreement": round(float(table[held][k]), 4),
                      "training_worst": round(float(min(v[k] for n, v in table.items() if n != held)), 4),
                      "oracle": round(float(table[held].max()), 4)})
    return folds


#: ``--scale``: the hand length the thresholds are multiples of. ``m``: the thumb metacarpal (seed 001 eq 3,
#: the shipped one); ``middle``: half the middle finger's mcp-to-tip length; ``knuckles``: half the index-to-
#: pinky mcp distance (both halved to sit near m, ~0.04-0.05 m, so the same alpha grid covers them).
SCALES = ("m", "index", "middle", "knuckles")


def scale_lengths(frames, scale: str) -> dict | None:
    """Per ``(side, hand_id)`` the median of the chosen hand length over its frames (None for ``m``: measured
    by :func:`vgrasp.gestures.grab.hand_tracks` itself)."""
    if scale in ("m", "index"):
        return None
    per: dict = {}
    for f in frames:
        for h in f.hands:
            if scale == "middle":
                v = 0.5 * float(np.linalg.norm(np.diff(h.joints[2], axis=0), axis=1).sum())
            else:
                v = 0.5 * float(np.linalg.norm(h.joints[1, 0] - h.joints[4, 0]))
            per.setdefault((h.side, h.hand_id), []).append(v)
    return {k: float(np.median(v)) for k, v in per.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=DEFAULT_DIR)
    ap.add_argument("--step", type=float, default=None, help=f"grid step (default {STEP_M} with m, half that with index)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cv", action="store_true", help="leave-one-recording-out cross-validation, per gesture")
    cfg = GraspConfig()
    ap.add_argument("--scale", choices=SCALES, default=cfg.gesture_scale, help="the hand length the thresholds scale with")
    ap.add_argument("--pinch", choices=("mean", "nearest"), default=cfg.pinch_value, help="the pinch value")
    args = ap.parse_args(argv)
    step = args.step if args.step is not None else STEP_M / (INDEX_OVER_M if args.scale == "index" else 1.0)
    files = sorted(args.dir.glob("*.json*"))
    if not files:
        print(f"no recordings in {args.dir}", file=sys.stderr)
        return 2
    tracks = {}
    for f in files:
        frames = read_recording(f).frames
        tracks[f.name] = hand_tracks(frames, scale_lengths(frames, args.scale))
    grids = {g: grid(step, "grab" if g == "grab" else args.pinch, args.scale) for g in ("grab", "pinch")}
    table = {g: gesture_table(tracks, g, *grids[g], args.scale, args.pinch) for g in ("grab", "pinch")}
    result = {"scale": args.scale, "pinch_value": args.pinch}
    for gesture in ("grab", "pinch"):
        alphas, betas = grids[gesture]
        k = choose(table[gesture])
        result[gesture] = {
            "alpha": float(alphas[k]),
            "beta": float(betas[k]),
            "agreement": {name: round(float(v[k]), 4) for name, v in table[gesture].items()},
            "whole_set": round(whole_set(tracks, gesture, alphas[k], betas[k], args.scale, args.pinch), 4),
        }
    # the seed's single shared pair (one grid for both gestures), for comparison
    alphas, betas = grids["grab"]
    shared = {"grab": table["grab"], "pinch": gesture_table(tracks, "pinch", alphas, betas, args.scale, args.pinch)}
    both = {n: np.minimum(shared["grab"][n], shared["pinch"][n]) for n in shared["grab"]}
    k = choose(both)
    result["shared"] = {
        "alpha": float(alphas[k]),
        "beta": float(betas[k]),
        "agreement": {
            n: {"grab": round(float(shared["grab"][n][k]), 4), "pinch": round(float(shared["pinch"][n][k]), 4)}
            for n in both
        },
    }
    if args.cv:
        happens = occurs(tracks)
        result["cv"] = {}
        for g in ("grab", "pinch"):
            folds = [dict(f, gesture_occurs=happens[g][f["held_out"]]) for f in leave_one_out(table[g], *grids[g])]
            # pooled over the folds: every hand-frame judged by the pair chosen without its recording
            a = n = 0
            for f in folds:
                frames_held = sum(len(tr.t) for tr in tracks[f["held_out"]])
                a, n = a + f["agreement"] * frames_held, n + frames_held
            result["cv"][g] = folds
            result.setdefault("cv_whole_set", {})[g] = round(a / n, 4)
    result["m"] = {f"{name}:{tr.key[0]}/{tr.key[1]}": round(tr.m, 5) for name, trs in tracks.items() for tr in trs}
    result["index"] = {f"{name}:{tr.key[0]}/{tr.key[1]}": round(tr.index, 5) for name, trs in tracks.items() for tr in trs}
    result["grid"] = {g: {"alpha": [float(grids[g][0].min()), float(grids[g][0].max())], "beta_max": float(grids[g][1].max()),
                          "step": step, "pairs": len(grids[g][0])} for g in grids}
    if args.json:
        print(json.dumps(result))
        return 0
    g, p, s = result["grab"], result["pinch"], result["shared"]
    print(f"scale {args.scale}, pinch value {args.pinch}")
    print(f"grab:  alpha={g['alpha']:.3f} beta={g['beta']:.3f}    pinch: alpha={p['alpha']:.3f} beta={p['beta']:.3f}"
          f"    (shared single pair: alpha={s['alpha']:.3f} beta={s['beta']:.3f})")
    print(f"{'recording':28s} {'grab':>7s} {'pinch':>7s}   {'shared grab':>11s} {'shared pinch':>12s}")
    for name in g["agreement"]:
        print(f"{name:28s} {g['agreement'][name]:7.3f} {p['agreement'][name]:7.3f}   "
              f"{s['agreement'][name]['grab']:11.3f} {s['agreement'][name]['pinch']:12.3f}")
    print(f"{'whole set (pooled)':28s} {g['whole_set']:7.3f} {p['whole_set']:7.3f}")
    for gesture, folds in result.get("cv", {}).items():
        print(f"\nleave-one-recording-out, {gesture} (pooled over the held-out recordings: {result['cv_whole_set'][gesture]:.3f}):")
        print(f"{'held out':28s} {'alpha':>6s} {'beta':>6s} {'held-out':>9s} {'train worst':>11s} {'oracle':>7s} occurs")
        for f in folds:
            print(f"{f['held_out']:28s} {f['alpha']:6.3f} {f['beta']:6.3f} {f['agreement']:9.3f} "
                  f"{f['training_worst']:11.3f} {f['oracle']:7.3f} {'yes' if f['gesture_occurs'] else 'no'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
