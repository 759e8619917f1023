"""``vgrasp bench``: per-frame cost of the pipeline against the physics alone, and other speeds."""
from __future__ import annotations

import sys
import time

from . import policy
from ._common import print_json

#: Units of the keys whose names do not say it (the rest by suffix, :func:`unit_of`).
UNITS = {
    "ratio": "×", "realtime_factor": "×", "shoot_realtime_factor": "×", "filter_ratio": "×", "stereo_ratio": "×",
    "rules_speedup_vs_numpy": "×", "stereo_parallel_speedup": "×", "steps_per_frame": "steps/frame",
    "frames": "frames", "solver_iterations": "iterations", "mesh_candidates": "candidates", "mesh_objects": "objects",
    "fcl_calls_per_candidate": "calls/candidate", "accelerated": "", "stereo_renderer": "", "stereo_eye": "px",
}
#: Unit by key suffix, longest first.
SUFFIX_UNITS = (("_per_s", "/s"), ("_us", "µs"), ("_ms", "ms"), ("_fps", "pictures/s"), ("_hz", "Hz"),
                ("_mm", "mm"), ("_speedup", "×"), ("_ratio", "×"), ("_factor", "×"), ("_s", "s"))
#: Keys printed first (the frame pipeline: the bench's headline), with their targets.
HEADLINE = (("frame_us", "frame pipeline, per tracking frame", None),
            ("raw_step_us", "stepSimulation alone, same world and substeps", None),
            ("ratio", "pipeline / physics alone", "≤ 1.3"),
            ("realtime_factor", "real-time factor at 110 Hz tracking", "≥ 10"))


def register(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="measure the per-frame pipeline against stepSimulation alone (same run, same scene)",
        description="Benchmarks, each against a baseline measured in the same run: the cost of one "
        "tracking frame through the whole pipeline (parse, validate, filter, retarget, drive, physics "
        "substeps, health check, contact read-out) vs stepSimulation alone with the same substeps; "
        "the ratio and the real-time factor at 110 Hz tracking; plus the other components' speeds. "
        "Key 'accelerated' is always false (there is no compiled fast path; kept for older readers). "
        "Takes about a minute; a progress line on stderr says which part runs.",
    )
    policy.add_json(p)
    p.set_defaults(func=run)


def unit_of(key: str) -> str:
    """The unit a bench key is measured in (``"µs"``, ``"/s"``, ``"×"``, ...)."""
    if key in UNITS:
        return UNITS[key]
    for suffix, unit in SUFFIX_UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def fmt_value(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        a = abs(v)
        if a >= 1e6:
            return f"{v:,.0f}"
        if a >= 100:
            return f"{v:,.1f}"
        if a >= 1:
            return f"{v:.3f}"
        return f"{v:.4g}"
    if v is None:
        return "—"
    return str(v)


def table_rows(r: dict) -> list[tuple[str, str, str, str]]:
    """``(key, value, unit, note)`` rows: the headline keys first, then every other key."""
    rows = []
    for key, note, target in HEADLINE:
        if key in r:
            rows.append((key, fmt_value(r[key]), unit_of(key), note + (f" (target {target})" if target else "")))
    shown = {k for k, _, _ in HEADLINE}
    rows += [(k, fmt_value(v), unit_of(k), "") for k, v in r.items() if k not in shown]
    return rows


class _Progress:
    """One progress line on stderr: a live status on a terminal, else a line per part."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.n = 0
        self.status = None
        if enabled and sys.stderr.isatty():
            from rich.console import Console

            self.status = Console(stderr=True).status("bench: starting")
            self.status.start()

    def __call__(self, what: str) -> None:
        if not self.enabled:
            return
        self.n += 1
        line = f"bench: measuring {what} (part {self.n}, {time.perf_counter() - self.t0:.0f} s so far)"
        if self.status is not None:
            self.status.update(line)
        else:
            print(line, file=sys.stderr, flush=True)

    def stop(self) -> None:
        if self.status is not None:
            self.status.stop()


def run(args) -> int:
    from ..bench import run_all

    note = _Progress(not args.json)
    try:
        r = run_all(progress=note)
    finally:
        note.stop()
    if args.json:
        print_json(r)
        return 0
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"vgrasp bench ({time.perf_counter() - note.t0:.0f} s)", title_justify="left")
    t.add_column("key")
    t.add_column("value", justify="right")
    t.add_column("unit")
    t.add_column("")
    for key, value, unit, text in table_rows(r):
        t.add_row(key, value, unit, text, end_section=key == HEADLINE[-1][0])
    con = Console()
    con.print(t)
    return 0
