"""Threshold sweeps: grasp-rule settings scored against the physics ground truth.

A sweep (:class:`SweepConfig`, a TOML file in ``experiments/sweeps/``) names objects, a number of
candidates per object, the physics frictions to test and a grid of rule settings (θ, pairing, μ,
finger_force). The work is split into tasks of a few candidates (:func:`build_tasks`); each task
generates its candidates, computes their fcl contacts once and their physics outcome once per
physics friction (:class:`~vgrasp.validate.pipeline.Pipeline`). Tasks run on any
:mod:`vgrasp.runner` executor and land in its SQLite store, one row per task (resumable after a
kill). :func:`analyse` then computes the verdicts of *every* setting for every candidate at once
(:func:`vgrasp.rules.evaluate_settings`) and scores them against physics per material: precision,
recall, F1, accuracy, the recommended setting, plots.

See ``docs/tuning.md``.
"""
from __future__ import annotations

import csv
import json
import math
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .config import (ANGLE_MODES, ANGLE_RANGE_DEG, MAX_FINGER_FORCE_N, MAX_FRICTION, PAD_CONTACT_RADIUS_M, PAIRINGS,
                     GraspConfig, friction_angle_deg)
from .configio import (Config, ConfigError, check_number, choice, choices, custom, integer, number, numbers, table,
                       text)
from .contacts import FingerContacts
from .geometry.candidates import CandidateConfig
from .geometry.fcl_contacts import finger_contacts_from_dict
from .sim.squeeze import MAX_SQUEEZE_N
from .rules import CandidateBatch, SettingsGrid, evaluate_configs, evaluate_settings
from .runner import (
    RunStore,
    Task,
    batch_size_for,
    batch_tasks,
    run_tasks,
    unbatch,
    worker_resource,
)
from .runner.store import manifest_hash
from .units import GRAVITY
from .validate.metrics import agreement, best_setting
from .validate.physics_truth import TruthProtocol
from .validate.pipeline import MATERIAL, Pipeline, friction_label, number_text, split_truth_label, truth_label

#: Per-candidate cost estimates (s) that decide the task size (never a timing of the run itself: the
#: batch size fixes the task keys, which must be the same when a run resumes). Measured here:
#: candidate generation + contacts 10–35 ms; rebuilding the physics world ~15 ms; one 240 Hz step
#: of hand + object at 50 solver iterations ~300 µs (docs/pybullet.md: 290–330 µs; 131 µs at 10). Runs that
#: fail stop early, so these are upper bounds.
EST_GEOMETRY_S = 0.025
EST_WORLD_S = 0.015
EST_STEP_S = 300e-6
#: Files written next to the store.
RECORDS_FILE = "candidates.jsonl"
#: The group of all candidates together (every material), per physics friction: more physically
#: stable examples than any one material, so the clearest view of the rule-vs-physics μ gap.
POOLED = "all"
METRICS_FILE = "metrics.csv"
SUMMARY_FILE = "summary.json"


def _names(value, name: str) -> tuple[str, ...]:
    objs = (value,) if isinstance(value, str) else tuple(value) if isinstance(value, (list, tuple)) else None
    if not objs or any(not isinstance(o, str) or not o for o in objs) or len(set(objs)) != len(objs):
        raise ValueError(f"{name} must be distinct non-empty names, got {value!r:.80}")
    return objs


def _physics_frictions(value, name: str) -> tuple:
    pf = (value,) if isinstance(value, (str, int, float)) else tuple(value)
    out = []
    for v in pf:
        if v == MATERIAL:
            out.append(MATERIAL)
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 <= v <= MAX_FRICTION:
            out.append(float(v))
        else:
            raise ValueError(f"{name} entries must be 'material' or numbers in [0, {MAX_FRICTION:g}], got {v!r}")
    if not out or len({friction_label(v) for v in out}) != len(out):
        raise ValueError(f"{name} must be distinct and non-empty, got {list(pf)}")
    return tuple(out)


def _squeezes(value, name: str) -> tuple[float, ...]:
    seq = (value,) if isinstance(value, (int, float)) else tuple(value) if isinstance(value, (list, tuple)) else None
    if seq is None:
        raise ValueError(f"{name} must be a list of pad forces > 0 (N), got {value!r:.80}")
    out = tuple(check_number(v, name, gt=0, le=MAX_SQUEEZE_N, unit="N") for v in seq)  # as TruthProtocol.squeeze_n
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must be distinct, got {list(seq)}")
    return out


def _flags(value, name: str) -> tuple[bool, ...]:
    seq = (value,) if isinstance(value, bool) else tuple(value) if isinstance(value, (list, tuple)) else None
    if not seq or any(not isinstance(v, bool) for v in seq) or len(set(seq)) != len(seq):
        raise ConfigError(f"{name} must be a non-empty list of distinct true / false, got {value!r:.60}")
    return seq


#: The keys of a torque setting in the analysis: ``best`` and ``default_grid`` carry them only for a
#: grid that sweeps the torque rule (so a grid without it writes the summary it wrote); every
#: ``metrics.csv`` row has them as its last three columns.
TORQUE_KEYS = ("torque", "torque_pad_radius_m", "torque_swing_m")


@dataclass(frozen=True)
class SweepGrid(Config):
    """The rule settings swept (their Cartesian product).

    Defaults: θ 30°–170° in 10° steps around the seed's 90° (seed 001 §4.1), both pairings
    (docs/rules.md), rule μ 0.1–1.2 (finger friction on common materials spans ~0.2–1.0, Derler &
    Gerhardt 2012), finger_force 2, 5 (docs/rules.md's default) and 10 N.
    """

    what = "grid"

    angle_deg: tuple[float, ...] = numbers(tuple(float(a) for a in range(30, 171, 10)), gt=ANGLE_RANGE_DEG[0],
                                           lt=ANGLE_RANGE_DEG[1], unit="degrees", distinct=True)
    pairing: tuple[str, ...] = choices(PAIRINGS, PAIRINGS)
    friction: tuple[float, ...] = numbers((0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2), ge=0,
                                          le=MAX_FRICTION, distinct=True)
    finger_force: tuple[float, ...] = numbers((2.0, 5.0, 10.0), gt=0, le=MAX_FINGER_FORCE_N, unit="N",
                                              distinct=True)
    # Rule 2's threshold modes (docs/rules.md): "fixed" alone by default, so a grid written before the
    # other modes existed sweeps what it swept; "coulomb" and "friction" take θ_crit from the setting's μ.
    angle_mode: tuple[str, ...] = choices(("fixed",), ANGLE_MODES)
    # 1e-5 m²: docs/rules.md's default (Rule 1 is not swept).
    collinear_area: float = number(1e-5, ge=0, unit="m²")
    # The torque rule (docs/rules.md, "The torque rule"): off alone by default, so a grid written before
    # it was swept sweeps what it swept; a torque-off setting ignores the pad radii and swings (not
    # repeated per value). Bounds as GraspConfig's torque_pad_radius_m and torque_swing_m.
    torque: tuple[bool, ...] = custom((False,), _flags)
    torque_pad_radius_m: tuple[float, ...] = numbers((PAD_CONTACT_RADIUS_M,), gt=0, le=0.1, unit="m", distinct=True)
    torque_swing_m: tuple[float, ...] = numbers((0.0,), ge=0, le=0.1, unit="m", distinct=True)

    def settings(self) -> SettingsGrid:
        return SettingsGrid.product(self.angle_deg, self.pairing, self.friction, self.finger_force,
                                    angle_modes=self.angle_mode, torques=self.torque,
                                    torque_pad_radii_m=self.torque_pad_radius_m, torque_swings_m=self.torque_swing_m)

    @property
    def sweeps_torque(self) -> bool:
        """Whether a setting has the torque rule on (then the outputs carry :data:`TORQUE_KEYS`)."""
        return any(self.torque)

    def __len__(self) -> int:
        variants = SettingsGrid.torque_variants(self.torque, self.torque_pad_radius_m, self.torque_swing_m)
        return (len(self.angle_deg) * len(self.pairing) * len(self.friction) * len(self.finger_force)
                * len(self.angle_mode) * len(variants))


#: Candidate indices per object a sweep may take: 100,000 (the shipped study takes 40; the tasks are
#: built up front, and 10^9 ran the machine out of memory before any work).
MAX_CANDIDATES = 100_000
#: Settings a grid may have: the analysis holds a verdict per candidate and setting in memory
#: (the largest shipped grid, study_pads_soft_torque.toml, has 14,850).
MAX_SETTINGS = 1_000_000
#: What a sweep's name may be: it names the default output folder, ``sweeps/NAME``.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class SweepConfig(Config):
    """A sweep: objects × candidates × physics frictions, scored over a grid of rule settings.

    name : label of the study; objects : names or paths (:func:`vgrasp.objects.resolve_object`);
    candidates : candidate indices per object (an index whose attempts all fail has no candidate);
    seed : candidate RNG seed; hand : "right" | "left" (shipped default hands);
    physics_friction : μ values the physics uses — ``"material"`` (each object's own μ) and/or
    numbers; physics_squeeze : the pads' commanded forces (N) the physics presses with, each run at
    every physics friction — empty (the default) runs the protocol's ``squeeze_n`` alone, as a
    sweep written before this key did; the pad squeeze only; grid, protocol, candidate :
    :class:`SweepGrid`, :class:`TruthProtocol`,
    :class:`CandidateConfig`; batch : candidates per task (default from the cost estimates, so a
    task computes for ~0.3 s).
    """

    what = "sweep"

    name: str = text()
    objects: tuple[str, ...] = custom(convert=_names)
    candidates: int = integer(ge=1, le=MAX_CANDIDATES)
    seed: int = integer(0, ge=0)
    hand: str = choice("right", ("right", "left"))
    physics_friction: tuple = custom((MATERIAL,), _physics_frictions)
    physics_squeeze: tuple = custom((), _squeezes)
    grid: SweepGrid = table(SweepGrid)
    protocol: TruthProtocol = table(TruthProtocol)
    candidate: CandidateConfig = table(CandidateConfig)
    batch: int | None = integer(None, ge=1, optional=True)

    def __post_init__(self):
        if not NAME_PATTERN.fullmatch(self.name):
            raise ConfigError(f"name must be a plain name (letters, digits, '.', '_', '-'; it names the default "
                              f"output folder sweeps/NAME), got {self.name!r:.80}")
        if len(self.grid) > MAX_SETTINGS:
            raise ConfigError(f"grid: {len(self.grid):,} settings, more than the {MAX_SETTINGS:,} the analysis holds "
                              f"in memory with the candidates; sweep fewer values per axis")
        if self.physics_squeeze and self.protocol.squeeze != "pads":
            raise ConfigError(f"physics_squeeze needs the pad squeeze ([protocol] squeeze = \"pads\"), "
                              f"got squeeze = {self.protocol.squeeze!r}")
        keys = [key for key, _ in self.truth_labels()]
        names = [group_name(POOLED, key) for key in keys]
        if len(set(names)) != len(names):
            raise ConfigError(f"physics_friction / physics_squeeze: values that print alike give one group twice "
                              f"({', '.join(n for n in names if names.count(n) > 1)})")

    # -- derived ------------------------------------------------------------------------------------
    @property
    def sweeps_squeeze(self) -> bool:
        """Whether some physics squeeze differs from the protocol's own (then the records, the resume
        key and the groups carry the squeeze)."""
        return any(s is not None for s in self.squeezes)

    @property
    def squeezes(self) -> tuple:
        """The physics squeezes as the pipeline takes them: ``None`` for the protocol's own
        ``squeeze_n`` (its outcomes keep the plain friction labels), else the force in N."""
        if not self.physics_squeeze:
            return (None,)
        return tuple(None if v == self.protocol.squeeze_n else v for v in self.physics_squeeze)

    def truth_labels(self) -> list[tuple[str, float | None]]:
        """``(record key, squeeze)`` per physics outcome of a candidate, in the order they are run and
        grouped (:func:`~vgrasp.validate.pipeline.truth_label`)."""
        return [(truth_label(f, sq), sq) for sq in self.squeezes for f in self.physics_friction]

    def per_candidate_s(self) -> float:
        """Estimated compute time of one candidate (s), from the constants above."""
        runs = len(self.physics_friction) * len(self.squeezes)
        return EST_GEOMETRY_S + runs * (EST_WORLD_S + self.protocol.total_steps * EST_STEP_S)

    def batch_size(self) -> int:
        return self.batch if self.batch is not None else batch_size_for(self.per_candidate_s())

    def setup(self) -> dict:
        """What a worker needs to evaluate a candidate (JSON-able)."""
        d = {"hand": self.hand, "seed": self.seed, "candidate": asdict(self.candidate),
             "protocol": asdict(self.protocol), "physics_friction": list(self.physics_friction)}
        if self.sweeps_squeeze:  # absent otherwise: a sweep written before the key keeps its resume key
            d["physics_squeeze"] = list(self.squeezes)
        return d

    def to_dict(self) -> dict:
        d = {"name": self.name, "objects": list(self.objects), "candidates": self.candidates, "seed": self.seed,
             "hand": self.hand, "physics_friction": list(self.physics_friction), "grid": asdict(self.grid),
             "protocol": asdict(self.protocol), "candidate": asdict(self.candidate), "batch": self.batch_size()}
        if self.sweeps_squeeze:
            d["physics_squeeze"] = list(self.physics_squeeze)
        return d

    def manifest(self) -> dict:
        """Everything that determines the stored results (the store's resume key)."""
        from . import __version__

        d = self.to_dict()
        d.pop("grid")  # the grid only enters the analysis, which reruns from the stored rows
        d["vgrasp_version"] = __version__
        return d


def sweep_config_from_dict(data: dict) -> SweepConfig:
    """Build a :class:`SweepConfig` from a mapping as read from TOML (unknown keys refused)."""
    return SweepConfig.from_dict(data)


def load_sweep_config(path) -> SweepConfig:
    """Read a sweep TOML file; ``InputError`` naming the file for unreadable TOML, invalid values or a
    name that resolves to no object (:func:`check_names`), before anything runs."""
    config = SweepConfig.from_toml(path)
    check_names(config, path)
    return config


def check_names(config: SweepConfig, source=None) -> None:
    """Resolve every object name and path of ``config`` now (a typo is one line naming the file and the
    value), so no task runs — and no run store is written — for a config that cannot finish."""
    from .errors import InputError
    from .objects import resolve_object

    for name in config.objects:
        try:
            resolve_object(name)
        except (InputError, ValueError) as exc:
            raise ConfigError(f"objects: {exc}", path=None if source is None else str(source)) from None


# -- tasks ----------------------------------------------------------------------------------------------
def setup_pipeline(setup: dict) -> Pipeline:
    """A new :class:`~vgrasp.validate.pipeline.Pipeline` for a sweep's :meth:`SweepConfig.setup`: its hand,
    candidate config, protocol and seed (a sweep's candidates and truth, rerun exactly)."""
    return Pipeline(setup["hand"], CandidateConfig(**setup["candidate"]), TruthProtocol(**setup["protocol"]),
                    setup["seed"])


def _pipeline(setup: dict) -> Pipeline:
    key = "vgrasp.sweep.pipeline:" + manifest_hash(setup)[:16]

    def make() -> Pipeline:
        return setup_pipeline(setup)

    return worker_resource(key, make)


def sweep_item(index: int, object_name: str, setup: dict) -> dict:
    """One candidate of one object (runs in a worker; module-level so workers can import it)."""
    return _pipeline(setup).run_index(object_name, index, setup["physics_friction"],
                                      tuple(setup.get("physics_squeeze", (None,))))


def build_tasks(config: SweepConfig) -> list[Task]:
    """The sweep's tasks: per object, consecutive candidate indices in batches; keys
    ``"<object>/<first>-<last>"`` (zero-padded)."""
    setup = config.setup()
    size = config.batch_size()
    tasks: list[Task] = []
    for name in config.objects:
        tasks += batch_tasks(sweep_item, range(config.candidates), size, prefix=name, args=(name, setup))
    return tasks


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run_sweep` did: the runner's report and the analysis (None when unfinished)."""

    out: Path
    total: int
    done: int
    computed: int
    elapsed_s: float
    executor: str
    analysis: dict | None


def run_sweep(config: SweepConfig, out, executor, *, progress: Callable[[int, int], None] | None = None,
              fresh: bool = False, command: Any = None, plots: bool = True, analysis_dir=None) -> SweepRun:
    """Run (or resume) a sweep into ``out`` and analyse it.

    Parameters
    ----------
    config : SweepConfig
    out : output folder (the store ``results.sqlite`` and the analysis files go there)
    executor : a :mod:`vgrasp.runner` executor
    progress : callable(done, total), optional
    fresh : discard a previous run in ``out``
    command : recorded in the store (e.g. ``sys.argv``)
    plots : write the PNG plots
    analysis_dir : where the analysis files go (default ``out``); the CLI passes its staging folder,
        which it moves into ``out`` when the command finishes, so an interrupt while they are written
        leaves none half-written
    """
    out = Path(out)
    check_names(config)
    tasks = build_tasks(config)
    with RunStore.open(out, config.manifest(), command=command, fresh=fresh, executor=executor.describe()) as store:
        report = run_tasks(store, tasks, executor, progress=progress)
        records = unbatch(store.results())
        store.close("finished" if report.done == report.total else "interrupted")
    analysis = None
    if report.done == report.total:
        analysis = analyse(config, records, out if analysis_dir is None else analysis_dir, plots=plots)
    return SweepRun(out, report.total, report.done, report.computed, report.elapsed_s, report.executor, analysis)


# -- analysis -------------------------------------------------------------------------------------------
def _fc(rec: dict) -> FingerContacts:
    return finger_contacts_from_dict(rec["contacts"])


def analyse(config: SweepConfig, records: Sequence[dict], out=None, *, plots: bool = True) -> dict:
    """Verdicts of every setting for every candidate, scored against physics per group.

    A group is a material (the objects' material names) at one physics friction: ``"wood"`` for
    the material's own μ, ``"wood@0.3"`` for a numeric one; at a physics squeeze other than the
    protocol's ``squeeze_n`` the force follows (``"wood@8N"``, ``"wood@0.3@8N"``; every group then
    has ``physical_squeeze``, N). Returns (and writes to ``out`` when given:
    ``metrics.csv``, ``candidates.jsonl``, ``summary.json``, plots) a dict with ``groups`` →
    ``{group: {"best": {...}, "default": {...}, "default_grid": {...}, "candidates", "stable",
    "physical_friction"}}``: ``default`` is the shipped default configuration (``GraspConfig()``,
    each candidate judged at its object's μ for the group, as the engine would), ``default_grid`` the
    grid point nearest it.
    """
    recs = [r for r in records if r.get("candidate") is not None]
    grid = config.grid.settings()
    torque = config.grid.sweeps_torque
    fcs = [_fc(r) for r in recs]
    dist = np.array([[0.0, 0.0, -r["mass"] * GRAVITY] for r in recs]).reshape(-1, 3)
    # the objects' centres of mass (the torque rule's moment centre), only needed when it is swept
    com = _object_coms(recs) if torque else None
    t0 = time.perf_counter()
    batch = CandidateBatch.from_finger_contacts(fcs, dist, com) if recs else None
    if recs:
        grasped = evaluate_settings(batch, grid, config.grid.collinear_area).grasped
    else:
        grasped = np.zeros((0, len(grid)), bool)
    runs = config.truth_labels()
    labels = [key for key, _ in runs]
    materials = np.array([r["material"] for r in recs])
    shipped = {label: _shipped_default(batch, recs, materials, label) for label in labels}
    verdict_s = time.perf_counter() - t0
    groups: dict[str, dict] = {}
    rows = []
    setting = [grid.setting(i) for i in range(len(grid))]
    # the rows keep their columns in the order they had; the torque keys come last
    plain = [{k: v for k, v in st.items() if k not in TORQUE_KEYS} for st in setting]
    extra = [{k: st[k] for k in TORQUE_KEYS} for st in setting]
    for label, squeeze in runs:
        for mat in sorted(set(materials.tolist())) + [POOLED]:
            m = np.ones(len(recs), bool) if mat == POOLED else materials == mat
            if not m.any():
                continue
            truth = np.array([recs[i]["truth"][label]["stable"] for i in np.nonzero(m)[0]], dtype=bool)
            mus = {float(recs[i]["truth"][label]["friction"]) for i in np.nonzero(m)[0]}
            mu_phys = mus.pop() if len(mus) == 1 else None  # pooled over materials at their own μ: mixed
            g = group_name(mat, label)
            a = agreement(grasped[m], truth)
            b = best_setting(a)
            f1, pr, rc, acc = a.f1, a.precision, a.recall, a.accuracy
            for i in range(len(grid)):
                rows.append({"group": g, **plain[i], "tp": int(a.tp[i]), "fp": int(a.fp[i]), "fn": int(a.fn[i]),
                             "tn": int(a.tn[i]), "precision": float(pr[i]), "recall": float(rc[i]), "f1": float(f1[i]),
                             "accuracy": float(acc[i]), **extra[i]})
            d = _default_index(grid, mu_phys if mu_phys is not None else GraspConfig().friction)
            sd = agreement(shipped[label][m], truth)
            groups[g] = {
                "material": mat, "physical_friction": mu_phys, "candidates": int(m.sum()), "stable": int(truth.sum()),
                "objects": sorted({recs[i]["object"] for i in np.nonzero(m)[0]}),
                "best": {**_row(setting[b], a, b),
                         "friction_ratio": (setting[b]["friction"] / mu_phys) if mu_phys else None,
                         # not a recommendation when no candidate is physically stable (every F1 = 0: the
                         # "best" is only the most-rejecting setting) or when the best accepts nothing
                         "supported": bool(truth.any()) and int(a.tp[b] + a.fp[b]) > 0,
                         **(extra[b] if torque else {})},
                # only when the sweep sweeps the squeeze, so a sweep without it writes the summary it wrote
                **({"physical_squeeze": config.protocol.squeeze_n if squeeze is None else squeeze}
                   if config.sweeps_squeeze else {}),
                "default": _metrics(sd, 0),
                "default_grid": None if d is None else _row(setting[d], a, d, torque),
                "_f1": f1, "_pr": pr, "_rc": rc,
            }
    result = {"name": config.name, "candidates": len(recs), "indices": len(records), "settings": len(grid),
              "verdict_s": verdict_s, "groups": {k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")}
                                                 for k, v in groups.items()}}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        with (out / METRICS_FILE).open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["group"])
            w.writeheader()
            w.writerows(rows)
        with (out / RECORDS_FILE).open("w") as fh:
            for r in records:
                fh.write(json.dumps(r) + "\n")
        if plots:
            result["plots"] = _plots(config, grid, groups, out)
        (out / SUMMARY_FILE).write_text(json.dumps(result, indent=1) + "\n")
    return result


def group_name(material: str, key: str) -> str:
    """The analysis group of a material (or :data:`POOLED`) at a physics outcome key
    (:func:`~vgrasp.validate.pipeline.truth_label`): ``"wood"``, ``"wood@0.3"``, ``"wood@8N"``,
    ``"wood@0.3@8N"`` (the μ as ``%g``)."""
    mu, squeeze = split_truth_label(key)
    g = material if mu == MATERIAL else f"{material}@{float(mu):g}"
    return g if squeeze is None else f"{g}@{number_text(squeeze)}N"


def _row(s: dict, a, i: int, torque: bool = False) -> dict:
    row = {"angle_deg": s["angle_deg"], "pairing": s["pairing"], "friction": s["friction"],
           "finger_force": s["finger_force"], "angle_mode": s["angle_mode"], "f1": float(a.f1[i]),
           "precision": float(a.precision[i]), "recall": float(a.recall[i]), "accuracy": float(a.accuracy[i]), "accepted": int(a.tp[i] + a.fp[i])}
    if torque:  # after the keys a grid without the torque rule writes
        row.update({k: s[k] for k in TORQUE_KEYS})
    return row


def object_coms(names) -> dict[str, np.ndarray]:
    """Each named object's centre of mass (3,) m in its frame (its mesh and density), once per name."""
    from .objects import ObjectGeometry, resolve_object

    return {n: np.asarray(ObjectGeometry.from_spec(resolve_object(n)).com, dtype=float) for n in sorted(set(names))}


def _object_coms(recs: Sequence[dict]) -> np.ndarray:
    """(C, 3) m each record's object centre of mass (:func:`object_coms`)."""
    coms = object_coms(r["object"] for r in recs)
    return np.array([coms[r["object"]] for r in recs]).reshape(-1, 3)


def _metrics(a, i: int) -> dict:
    return {"f1": float(a.f1[i]), "precision": float(a.precision[i]), "recall": float(a.recall[i]),
            "accuracy": float(a.accuracy[i]), "accepted": int(a.tp[i] + a.fp[i]), "tp": int(a.tp[i]),
            "fp": int(a.fp[i]), "fn": int(a.fn[i]), "tn": int(a.tn[i])}


def _shipped_default(batch, recs: Sequence[dict], materials: np.ndarray, label: str) -> np.ndarray:
    """(C,) verdicts of the shipped default configuration, each candidate at its object's μ for
    the physics friction ``label`` (the material's overrides resolved as the engine resolves them)."""
    out = np.zeros(len(recs), bool)
    if not recs:
        return out
    mus = np.array([float(r["truth"][label]["friction"]) for r in recs])
    cfg = GraspConfig()
    for mat in sorted(set(materials.tolist())):
        for mu in sorted(set(mus[materials == mat].tolist())):
            sel = np.nonzero((materials == mat) & (mus == mu))[0]
            v = evaluate_configs(batch.subset(sel), [cfg], material=mat, object_friction=mu)
            out[sel] = v.grasped[:, 0]
    return out


def _default_index(grid: SettingsGrid, mu: float) -> int | None:
    """The grid point nearest the engine's defaults (``GraspConfig()``'s θ, pairing and finger force,
    μ = the physical μ)."""
    if len(grid) == 0:
        return None
    cfg = GraspConfig()
    cost = (np.abs(grid.angle_deg - cfg.angle_deg) / 10 + (grid.opposition != (cfg.pairing == "opposition")) * 100
            + np.abs(grid.friction - mu) * 10 + np.abs(grid.finger_force - cfg.finger_force)
            + (grid.torque != cfg.torque) * 100)
    return int(np.argmin(cost))


def _plots(config: SweepConfig, grid: SettingsGrid, groups: dict, out: Path) -> dict:
    from .validate.plots import f1_heatmap, precision_recall

    angles, frictions = list(config.grid.angle_deg), list(config.grid.friction)
    made = {}
    for g, info in groups.items():
        b = info["best"]
        sel = ((grid.opposition == (b["pairing"] == "opposition")) & (grid.finger_force == b["finger_force"])
               & (grid.angle_mode() == b["angle_mode"]) & _same_torque(grid, b))
        f1 = np.zeros((len(angles), len(frictions)))
        for i in np.nonzero(sel)[0]:
            f1[angles.index(float(grid.angle_deg[i])), frictions.index(float(grid.friction[i]))] = info["_f1"][i]
        safe = "".join(ch if ch.isalnum() or ch in "-_@." else "_" for ch in g)
        mode = "" if len(config.grid.angle_mode) == 1 else f", {b['angle_mode']}"
        mode += torque_label(b)
        h = f1_heatmap(out / f"f1_{safe}.png", angles, frictions, f1,
                       f"{g}: F1 vs physics ({b['pairing']}, {b['finger_force']:g} N{mode}); "
                       f"{info['stable']}/{info['candidates']} stable", info["physical_friction"],
                       best=(angles.index(float(b["angle_deg"])), frictions.index(float(b["friction"]))),
                       theta_crit=friction_angle_deg)
        labels = ["opposition" if o else "all-pairs" for o in grid.opposition]
        p = precision_recall(out / f"pr_{safe}.png", info["_pr"], info["_rc"], labels, f"{g}: every setting",
                             best=_index_of(grid, b))
        made[g] = {"f1_heatmap": h.name, "precision_recall": p.name}
    return made


def _index_of(grid: SettingsGrid, b: dict) -> int:
    m = ((grid.angle_deg == b["angle_deg"]) & (grid.opposition == (b["pairing"] == "opposition"))
         & (grid.friction == b["friction"]) & (grid.finger_force == b["finger_force"])
         & (grid.angle_mode() == b["angle_mode"]) & _same_torque(grid, b))
    return int(np.nonzero(m)[0][0])


def torque_label(b: dict) -> str:
    """How a best setting ``b`` uses the torque rule, for titles and printed lines: ``""`` when the grid
    does not sweep it (``b`` has no :data:`TORQUE_KEYS`), else ``", no torque rule"`` or ``", torque
    rule a 5 mm swing 10 mm"``."""
    if "torque" not in b:
        return ""
    if not b["torque"]:
        return ", no torque rule"
    return f", torque rule a {b['torque_pad_radius_m'] * 1e3:g} mm swing {b['torque_swing_m'] * 1e3:g} mm"


def _same_torque(grid: SettingsGrid, b: dict) -> np.ndarray:
    """(S,) the settings with the torque values of ``b`` (all of them when ``b`` has none)."""
    if "torque" not in b:
        return np.ones(len(grid), bool)
    return ((grid.torque == b["torque"]) & (grid.torque_pad_radius_m == b["torque_pad_radius_m"])
            & (grid.torque_swing_m == b["torque_swing_m"]))


def _squeeze_of(info: dict) -> dict:
    """A group's ``physical_squeeze`` for the JSON objects, when the sweep sweeps the squeeze."""
    return {"physical_squeeze": info["physical_squeeze"]} if "physical_squeeze" in info else {}


def pooled_json(analysis: dict) -> dict:
    """The pooled groups (every material together) per physics friction: ``{"all": {...}, "all@0.3": ...}``."""
    return {g: {**info["best"], "physical_friction": info["physical_friction"], "candidates": info["candidates"],
                "stable": info["stable"], **_squeeze_of(info)}
            for g, info in analysis["groups"].items() if info["material"] == POOLED}


def default_json(analysis: dict) -> dict:
    """The ``default`` object of ``vgrasp sweep --json``: the shipped default configuration's
    metrics for every group of ``best`` and ``pooled``."""
    return {g: {**info["default"], "physical_friction": info["physical_friction"], "candidates": info["candidates"],
                "stable": info["stable"], **_squeeze_of(info)} for g, info in analysis["groups"].items()}


def best_json(analysis: dict) -> dict:
    """The ``best`` object of ``vgrasp sweep --json``: per group the issue's keys (+ extras)."""
    out = {}
    for g, info in analysis["groups"].items():
        if info["material"] == POOLED:
            continue
        b = info["best"]
        out[g] = {"angle_deg": b["angle_deg"], "pairing": b["pairing"], "friction": b["friction"], "f1": b["f1"],
                  "precision": b["precision"], "recall": b["recall"], "finger_force": b["finger_force"],
                  "accuracy": b["accuracy"], "physical_friction": info["physical_friction"],
                  "friction_ratio": b["friction_ratio"], "candidates": info["candidates"], "stable": info["stable"],
                  "supported": b["supported"], "angle_mode": b["angle_mode"],
                  **{k: b[k] for k in TORQUE_KEYS if k in b}, **_squeeze_of(info)}
    return out


__all__ = ["SweepConfig", "SweepGrid", "SweepRun", "analyse", "best_json", "default_json",
           "build_tasks", "group_name", "load_sweep_config", "object_coms", "pooled_json",
           "run_sweep", "setup_pipeline", "sweep_config_from_dict", "sweep_item", "torque_label"]
