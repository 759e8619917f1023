"""A finished ``vgrasp sweep --out`` folder as the analysis scripts beside this file read it.

One definition of: where the per-candidate records are (:data:`vgrasp.sweep.RECORDS_FILE`), which of
them can be judged (contacts and a physics truth, at a friction label), the one-line refusal when
the folder has none, and each object's centre of mass (:func:`vgrasp.sweep.object_coms`).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from vgrasp.sweep import RECORDS_FILE
from vgrasp.sweep import object_coms as sweep_object_coms
from vgrasp.validate.pipeline import friction_label, split_truth_label

__all__ = ["F1_TARGET", "friction_label", "judged", "missing", "object_coms", "outcome_name", "read_records",
           "squeeze_of"]

#: The study's target for the pooled best F1 (the ground-truth issue's; docs/physics_truth.md), drawn
#: on the pictures.
F1_TARGET = 0.9


def missing(run_dir: Path, tool: str) -> bool:
    """True (after a one-line message on stderr) when ``run_dir`` has no records file."""
    if (Path(run_dir) / RECORDS_FILE).is_file():
        return False
    print(f"{tool}: {Path(run_dir) / RECORDS_FILE}: not found (run `vgrasp sweep CONFIG --out DIR` first)",
          file=sys.stderr)
    return True


def read_records(run_dir: Path) -> list[dict]:
    """Every record of ``run_dir``, in file order."""
    with (Path(run_dir) / RECORDS_FILE).open() as fh:
        return [json.loads(line) for line in fh]


def judged(recs: list[dict], label: str | None = None) -> list[dict]:
    """The records with contacts and a physics truth (at friction label ``label`` when given)."""
    return [r for r in recs if r.get("contacts") and (label in (r.get("truth") or {}) if label else r.get("truth"))]


def outcome_name(key: str) -> str:
    """A physics outcome key as the tables print it: ``"materials' μ"``, ``"μ 0.3"``, ``"μ 0.3, 8 N"``."""
    mu, squeeze = split_truth_label(key)
    name = "materials' μ" if mu == "material" else f"μ {float(mu):g}"
    return name if squeeze is None else f"{name}, {squeeze:g} N"


def squeeze_of(outcome: dict, default: float) -> float:
    """The pad force (N) a physics outcome pressed with: its ``squeeze_n``, else the protocol's
    ``default`` (an outcome at the protocol's own squeeze does not record it)."""
    return float(outcome.get("squeeze_n", default))


def object_coms(names) -> dict[str, tuple[float, float, float]]:
    """Each named object's centre of mass (m, object frame; :func:`vgrasp.sweep.object_coms`), as tuples."""
    return {n: tuple(c.tolist()) for n, c in sweep_object_coms(names).items()}
