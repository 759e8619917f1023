"""Per candidate: geometry (pose, fcl contacts) once, physics truth once per μ — the unit of work of
``vgrasp grasps`` and ``vgrasp sweep``.

A :class:`Pipeline` lives in one worker: it caches each object's spec, geometry, mass and candidate
generator, and owns one :class:`~vgrasp.validate.physics_truth.TruthWorld` (one DIRECT client).
Results are plain JSON (``dict``), deterministic given the inputs.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ..geometry.candidates import CandidateConfig, CandidateGenerator, GraspCandidate
from ..geometry.fcl_contacts import finger_contacts_to_dict
from ..hand import default_hand
from ..objects import ObjectGeometry, ObjectSpec, resolve_object
from ..objects.mesh import mass_properties
from .physics_truth import TruthProtocol, TruthWorld

#: The physics friction label meaning "the object's own material μ".
MATERIAL = "material"


@dataclass(frozen=True, eq=False)
class ObjectSetup:
    """One object as the pipeline uses it."""

    spec: ObjectSpec
    geometry: ObjectGeometry
    mass: float
    generator: CandidateGenerator

    @property
    def material(self) -> str:
        return self.spec.material.name

    def physics_friction(self, label) -> float:
        """μ for a physics friction label: :data:`MATERIAL` or a number."""
        return float(self.spec.material.friction) if label == MATERIAL else float(label)


def friction_label(label) -> str:
    """The key under which a physics friction's outcome is stored (``"material"`` or ``"0.3"``)."""
    return MATERIAL if label == MATERIAL else repr(float(label))


def number_text(value: float) -> str:
    """The shortest text of ``value`` that reads back as it: ``%g`` when that round-trips (``2.5``,
    ``10``), else ``repr`` (``2.5000001``)."""
    v = float(value)
    short = f"{v:g}"
    return short if float(short) == v else repr(v)


def truth_label(label, squeeze_n: float | None = None) -> str:
    """The key of a physics outcome at a friction label and a pad squeeze: :func:`friction_label`
    for the protocol's own squeeze (``None``), else with ``"@<N>N"`` appended (``"material@8N"``,
    ``"0.3@2.5N"``; :func:`number_text`, so distinct forces get distinct keys)."""
    key = friction_label(label)
    return key if squeeze_n is None else f"{key}@{number_text(squeeze_n)}N"


def split_truth_label(key: str) -> tuple[str, float | None]:
    """``(friction label, squeeze N or None)`` of a :func:`truth_label` key (its inverse)."""
    mu, sep, rest = str(key).partition("@")
    if not sep:
        return mu, None
    if not rest.endswith("N"):
        raise ValueError(f"not a physics outcome key (FRICTION or FRICTION@<force>N), got {key!r}")
    return mu, float(rest[:-1])


class Pipeline:
    """Geometry + physics per candidate for one hand, candidate config, protocol and seed.

    Parameters
    ----------
    hand : "right" | "left"  (the shipped default hand models)
    candidates : CandidateConfig
    protocol : TruthProtocol
    seed : int
    """

    def __init__(self, hand: str = "right", candidates: CandidateConfig | None = None,
                 protocol: TruthProtocol | None = None, seed: int = 0):
        self.model = default_hand(hand)
        self.candidate_config = candidates or CandidateConfig()
        self.protocol = protocol or TruthProtocol()
        self.seed = int(seed)
        self._objects: dict[str, ObjectSetup] = {}
        self._world: TruthWorld | None = None

    @property
    def world(self) -> TruthWorld:
        if self._world is None:
            self._world = TruthWorld(self.model, self.protocol)
        return self._world

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None

    def object(self, name: str) -> ObjectSetup:
        """The cached setup of an object (anything :func:`~vgrasp.objects.resolve_object` accepts)."""
        hit = self._objects.get(name)
        if hit is None:
            spec = resolve_object(name)
            geom = ObjectGeometry.from_spec(spec)
            mass = float(mass_properties(geom.mesh, spec.material.density).mass)
            gen = CandidateGenerator(geom, self.model, self.candidate_config, self.seed)
            hit = ObjectSetup(spec, geom, mass, gen)
            self._objects[name] = hit
        return hit

    def run_candidate(self, name: str, candidate: GraspCandidate | None, frictions: Sequence = (MATERIAL,),
                      physics: bool = True, squeezes: Sequence = (None,)) -> dict:
        """JSON record of one candidate: pose, per-finger contacts, physics outcome per μ label and
        pad squeeze (``None``: the protocol's own; keys :func:`truth_label`; an outcome at another
        squeeze also records its ``squeeze_n``)."""
        obj = self.object(name)
        out = {"object": name, "index": None if candidate is None else candidate.index, "material": obj.material,
               "mass": obj.mass, "candidate": None, "contacts": None, "truth": {}}
        if candidate is None:
            return out
        out["index"] = candidate.index
        fc = obj.generator.contacts.finger_contacts(candidate.angles, candidate.palm_position, candidate.palm2world)
        out["candidate"] = candidate.to_dict()
        out["contacts"] = finger_contacts_to_dict(fc)
        if physics:
            for squeeze in squeezes:
                for label in frictions:
                    mu = obj.physics_friction(label)
                    res = self.world.run(obj.spec, candidate, mu, obj.generator.synergy, squeeze_n=squeeze)
                    extra = {} if squeeze is None else {"squeeze_n": float(squeeze)}
                    out["truth"][truth_label(label, squeeze)] = {"friction": mu, **extra, **res.to_dict()}
        return out

    def run_index(self, name: str, index: int, frictions: Sequence = (MATERIAL,), squeezes: Sequence = (None,)) -> dict:
        """Candidate ``index`` of object ``name`` generated, evaluated, and run in physics."""
        cand = self.object(name).generator.candidate(int(index))
        rec = self.run_candidate(name, cand, frictions, squeezes=squeezes)
        rec["index"] = int(index)
        return rec


__all__ = ["MATERIAL", "ObjectSetup", "Pipeline", "friction_label", "number_text", "split_truth_label", "truth_label"]
