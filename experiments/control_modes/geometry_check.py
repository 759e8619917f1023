"""How well the geometric fallbacks of vgrasp.gestures.poses agree with the device's own values.

Run: python3 experiments/control_modes/geometry_check.py [RECORDINGS_DIR]
Uses every recording whose hands carry the device's extended flags and strengths (layout 0.1).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from vgrasp.gestures.poses import geometric_extension, geometric_grab_strength, geometric_pinch_strength
from vgrasp.leap.playback import read_recording

DEFAULT_DIR = Path(__file__).resolve().parents[3] / "shared" / "leap-recordings"


def main(folder: Path) -> dict:
    ext_dev, ext_geo, g_dev, g_geo, p_dev, p_geo = [], [], [], [], [], []
    files = []
    for path in sorted(folder.glob("*.json*")):
        rec = read_recording(path)
        used = 0
        for frame in rec.frames:
            for h in frame.hands:
                if h.extended is None or h.grab_strength is None or h.pinch_strength is None:
                    continue
                used += 1
                ext_dev.append(h.extended)
                ext_geo.append(geometric_extension(h))
                g_dev.append(h.grab_strength)
                g_geo.append(geometric_grab_strength(h))
                p_dev.append(h.pinch_strength)
                p_geo.append(geometric_pinch_strength(h))
        if used:
            files.append(path.name)
    ed, eg = np.array(ext_dev), np.array(ext_geo)
    gd, gg, pd, pg = map(np.array, (g_dev, g_geo, p_dev, p_geo))
    return {
        "files": files,
        "hands": len(ed),
        "extended_agreement": dict(zip(("thumb", "index", "middle", "ring", "pinky"),
                                       np.round((ed == eg).mean(axis=0), 3).tolist())),
        "grab_mean_abs_diff": round(float(np.mean(np.abs(gd - gg))), 3),
        "grab_above_half_agreement": round(float(np.mean((gd > 0.5) == (gg > 0.5))), 3),
        "pinch_mean_abs_diff": round(float(np.mean(np.abs(pd - pg))), 4),
        "pinch_above_half_agreement": round(float(np.mean((pd > 0.5) == (pg > 0.5))), 3),
    }


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_DIR), indent=1))
