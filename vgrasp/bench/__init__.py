"""``vgrasp bench``: the benchmarks and the docs' pictures, above the library.

Nothing in the library imports this package (the import-linter contract in ``pyproject.toml``
keeps it so); it imports whatever it measures. Every benchmark is imported here at the top, so a
benchmark that no longer imports fails ``vgrasp bench`` (and the tests) instead of going missing
from its output.

* :mod:`.frame` — the frame pipeline against ``stepSimulation`` alone (``ratio``,
  ``realtime_factor``); :mod:`.rules`, :mod:`.filters`, :mod:`.arm`, :mod:`.geometry` (with
  :mod:`.validate` and :mod:`.sweep`), :mod:`.shooting`, :mod:`.stereo`, :mod:`.view` (``view_us``, ``view_ratio``) — the components;
  :mod:`.runner` — the run store and executors (not part of :func:`run_all`: docs/runner.md).
* :mod:`.fov_curve` (``vgrasp render fov-curve``), :mod:`.pictures` and :mod:`.source_pictures` —
  the measured curve and the pictures of docs/rendering.md.
"""
from __future__ import annotations

from typing import Callable

from .arm import bench_arm
from .filters import bench_filters
from .frame import bench_frame
from .geometry import bench_geometry
from .rules import bench_rules, bench_settings_verdicts
from .shooting import bench_shoot
from .stereo import bench_stereo
from .view import bench_view

#: (name, bench function, key renames) of every component benchmark, in the order they run.
PARTS: tuple[tuple[str, Callable[[], dict], dict[str, str]], ...] = (
    ("grasp rules", bench_rules, {}),
    ("many-settings verdicts", bench_settings_verdicts, {}),
    ("filters", bench_filters, {"ratio": "filter_ratio", "parse_us": "filter_bench_parse_us"}),
    ("arm kinematics", bench_arm, {}),
    ("geometry", bench_geometry, {}),
    ("shooting", bench_shoot, {}),
    ("stereo", bench_stereo, {}),
    ("browser view", bench_view, {}),
)


def run_all(progress: Callable[[str], None] | None = None) -> dict:
    """Every benchmark; one flat dict of the JSON keys the issues name, plus details.

    The frame pipeline's keys (``frame_us``, ``raw_step_us``, ``ratio``, ``realtime_factor``) come
    first; each component adds its own keys (renamed where two would collide).
    """
    out: dict = {}
    if progress:
        progress("frame pipeline")
    out.update(bench_frame())
    for name, func, renames in PARTS:
        if progress:
            progress(name)
        for k, v in func().items():
            out[renames.get(k, k)] = round(v, 4) if isinstance(v, float) else v
    if "view_us" in out:
        # target <= 0.10 (docs/view.md); against the steps of a world that holds nothing, what the
        # figures of docs/view.md were measured against (raw_step_us before its world ran the engine)
        out["view_ratio"] = round(out["view_us"] / out["raw_step_no_engine_us"], 4)
    return out


__all__ = ["PARTS", "bench_arm", "bench_filters", "bench_frame", "bench_geometry", "bench_rules",
           "bench_settings_verdicts", "bench_shoot", "bench_stereo", "run_all"]
