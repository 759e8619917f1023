"""``vgrasp rules check FILE.json``: judge contact sets with the grasp rules, without physics."""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ..config import (MAX_DISTURBANCE_N, MAX_FINGER_FORCE_N, MAX_FRICTION, MAX_MASS_KG, PAIRINGS, PRESETS, GraspConfig,
                      load_config)
from ..configio import one_line_text
from ..contacts import ELEMENTS, Contact
from ..errors import InputError
from ..rules import ObjectProps, evaluate
from . import policy

_CASE_KEYS = {"name", "object", "contacts", "disturbance"}
_OBJECT_KEYS = {"mass", "friction", "material", "com"}
_CONTACT_KEYS = {"finger", "position", "normal", "force", "bone"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rules",
        help="the grasp rules on contact sets (no physics)",
        description="Evaluate the grasp rules (Rule 1 position, Rule 2 normals, friction-cone "
        "anti-disturbance, optional wrench LP) on contact sets given as JSON.",
    )
    sub = p.add_subparsers(dest="rules_command", metavar="SUBCOMMAND")
    c = sub.add_parser(
        "check",
        help="judge the contact sets in FILE.json",
        description="Judge one case or {\"cases\": [...]}. A case: {\"name\"?, \"object\": {\"mass\": kg, "
        "\"friction\"?, \"material\"?, \"com\"?}, \"contacts\": [{\"finger\": thumb|index|middle|ring|pinky|palm, "
        "\"position\": [x,y,z] m, \"normal\": [nx,ny,nz] (the object's outward unit normal), \"force\"?: N}], "
        "\"disturbance\"?: [fx,fy,fz] N}. World z-up. force defaults to --finger-force per finger; "
        "disturbance defaults to gravity on the mass; an object's friction overrides --friction. "
        "Exit 0 whatever the verdict, 2 for invalid input.",
    )
    c.add_argument("file", metavar="FILE.json", type=policy.input_file, help="the case file")
    policy.add_json(c, '{"cases": [...]}')
    policy.add_config(c, "a GraspConfig (flags override it)", PRESETS)
    c.add_argument("--angle", type=policy.number(0, 180), metavar="DEG", help=f"Rule 2 threshold θ in degrees (default {GraspConfig().angle_deg:g}, strict >)")
    c.add_argument("--pairing", choices=PAIRINGS, help="Rule 2 pairing (default opposition; the seed's literal all-pairs is --config seed001)")
    c.add_argument("--friction", type=policy.number(0, MAX_FRICTION), metavar="MU", help="default friction coefficient μ (default 0.5)")
    c.add_argument("--finger-force", type=policy.number(0, MAX_FINGER_FORCE_N, open_min=True), metavar="N", help="normal force per finger without a force (default 5)")
    c.add_argument("--collinear-area", type=policy.number(0), metavar="M2", help="Rule 1 collinearity area in m² (default 1e-5)")
    c.add_argument("--wrench", action="store_true", help="also run the stricter wrench-space LP check")
    c.set_defaults(func=run_check)
    p.set_defaults(func=lambda args: _no_sub(p))


def _no_sub(parser) -> int:
    parser.print_help()
    return 2


def _config(args) -> GraspConfig:
    try:
        base = load_config(args.config) if args.config else GraspConfig()
        return base.override(
            angle_deg=args.angle,
            pairing=args.pairing,
            friction=args.friction,
            finger_force=args.finger_force,
            collinear_area=args.collinear_area,
            wrench=True if args.wrench else None,
        )
    except ValueError as exc:
        raise InputError(str(exc)) from None


def _load(path: str) -> Any:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read ({exc})") from None
    try:
        return json.loads(text, parse_constant=lambda c: _bad_constant(p, c))
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    except RecursionError:
        raise InputError(f"{p}: JSON nested too deeply") from None
    except ValueError as exc:  # an integer beyond Python's 4300-digit conversion limit
        raise InputError(f"{p}: not usable JSON ({one_line_text(exc)})") from None


def _bad_constant(p: Path, c: str):
    raise InputError(f"{p}: not valid JSON ({c} is not a number)")


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} must be a number, got {json.dumps(value)[:60]}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{where} must be finite, got {value}")
    return v


def _vec(value, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != 3:
        raise InputError(f"{where} must be a list of 3 numbers, got {json.dumps(value)[:60]}")
    return [_number(v, where) for v in value]


def parse_case(raw: Any, where: str) -> tuple[str, list[Contact], ObjectProps, list[float] | None]:
    """One case → (name, contacts, object, disturbance or None); raises InputError quoting the problem."""
    if not isinstance(raw, dict):
        raise InputError(f"{where} must be an object, got {json.dumps(raw)[:60]}")
    unknown = set(raw) - _CASE_KEYS
    if unknown:
        raise InputError(f"{where}: unknown keys {sorted(unknown)} (allowed: {sorted(_CASE_KEYS)})")
    name = raw.get("name", where)
    if not isinstance(name, str):
        raise InputError(f"{where}.name must be a string, got {json.dumps(name)[:60]}")
    obj = raw.get("object")
    if not isinstance(obj, dict) or "mass" not in obj:
        raise InputError(f"{where}.object must be an object with a mass (kg), got {json.dumps(obj)[:60]}")
    unknown = set(obj) - _OBJECT_KEYS
    if unknown:
        raise InputError(f"{where}.object: unknown keys {sorted(unknown)} (allowed: {sorted(_OBJECT_KEYS)})")
    mass = _number(obj["mass"], f"{where}.object.mass")
    if not 0 < mass <= MAX_MASS_KG:
        raise InputError(f"{where}.object.mass must be in (0, {MAX_MASS_KG:g}] kg, got {obj['mass']}")
    friction = None if obj.get("friction") is None else _number(obj["friction"], f"{where}.object.friction")
    if friction is not None and not 0 <= friction <= MAX_FRICTION:
        raise InputError(f"{where}.object.friction must be in [0, {MAX_FRICTION:g}], got {obj['friction']}")
    material = obj.get("material")
    if material is not None and not isinstance(material, str):
        raise InputError(f"{where}.object.material must be a string, got {json.dumps(material)[:60]}")
    com = None if obj.get("com") is None else tuple(_vec(obj["com"], f"{where}.object.com"))
    props = ObjectProps(mass, friction, material, com)

    items = raw.get("contacts")
    if not isinstance(items, list):
        raise InputError(f"{where}.contacts must be a list, got {json.dumps(items)[:60]}")
    contacts = []
    for i, c in enumerate(items):
        cw = f"{where}.contacts[{i}]"
        if not isinstance(c, dict):
            raise InputError(f"{cw} must be an object, got {json.dumps(c)[:60]}")
        unknown = set(c) - _CONTACT_KEYS
        if unknown:
            raise InputError(f"{cw}: unknown keys {sorted(unknown)} (allowed: {sorted(_CONTACT_KEYS)})")
        finger = c.get("finger")
        if finger not in ELEMENTS:
            raise InputError(f"{cw}.finger must be one of {list(ELEMENTS)}, got {json.dumps(finger)[:40]}")
        for key in ("position", "normal"):
            if key not in c:
                raise InputError(f"{cw} has no {key}")
        pos = _vec(c["position"], f"{cw}.position")
        nrm = _vec(c["normal"], f"{cw}.normal")
        force = None if c.get("force") is None else _number(c["force"], f"{cw}.force")
        if force is not None and force > MAX_FINGER_FORCE_N:
            raise InputError(f"{cw}.force must be at most {MAX_FINGER_FORCE_N:g} N, got {c['force']}")
        try:
            contacts.append(Contact(point=pos, normal=nrm, force=force, finger=finger, bone=c.get("bone")))
        except ValueError as exc:
            raise InputError(f"{cw}: {exc}") from None
    dist = None if raw.get("disturbance") is None else _vec(raw["disturbance"], f"{where}.disturbance")
    if dist is not None and math.hypot(*dist) > MAX_DISTURBANCE_N:
        raise InputError(f"{where}.disturbance must be at most {MAX_DISTURBANCE_N:g} N, got {raw['disturbance']}")
    return name, contacts, props, dist


def parse_cases(doc: Any, path: str) -> list[tuple[str, list[Contact], ObjectProps, list[float] | None]]:
    if isinstance(doc, dict) and "cases" in doc:
        if set(doc) - {"cases"}:
            raise InputError(f"{path}: a cases file has only the key 'cases', got {sorted(doc)}")
        if not isinstance(doc["cases"], list) or not doc["cases"]:
            raise InputError(f"{path}: 'cases' must be a non-empty list")
        return [parse_case(c, f"cases[{i}]") for i, c in enumerate(doc["cases"])]
    return [parse_case(doc, "case")]


def check(doc: Any, config: GraspConfig, path: str = "input") -> dict[str, Any]:
    """Judge every case; returns ``{"cases": [...]}`` (the ``--json`` output)."""
    out = []
    for name, contacts, props, dist in parse_cases(doc, path):
        try:
            e = evaluate(contacts, props, config, disturbance=dist)
        except ValueError as exc:  # e.g. one finger mixing contacts with and without a force
            raise InputError(f"{name}: {exc}") from None
        d = e.to_dict()
        out.append({"name": name, **d})
    return {"cases": out}


def _fmt(v, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def _table(result: dict[str, Any]) -> str:
    w = max([4] + [len(c["name"]) for c in result["cases"]])  # names in full, never cut
    head = f"{'case':{w}s} {'grasped':8s} {'rule1':6s} {'rule2':6s} {'min°':>7s} {'anti':6s} {'resist N':>9s} {'dist N':>8s}"
    lines = [head, "-" * len(head)]
    word = {True: "pass", False: "FAIL", None: "—"}
    for c in result["cases"]:
        r2, ad = c["rule2"], c["anti_disturbance"]
        lines.append(
            f"{c['name']:{w}s} {'yes' if c['grasped'] else 'no':8s} {word[c['rule1']['pass']]:6s} "
            f"{word[r2['pass']]:6s} {_fmt(r2['min_angle_deg'], '7.1f'):>7s} {word[ad['pass']]:6s} "
            f"{_fmt(ad['resist_n'], '9.3f'):>9s} {_fmt(ad['disturbance_n'], '8.3f'):>8s}"
        )
    lines.append("")
    for c in result["cases"]:
        lines.append(f"{c['name']}:")
        lines.extend(f"  - {r}" for r in c["reasons"])
    return "\n".join(lines)


def run_check(args: argparse.Namespace) -> int:
    config = _config(args)
    result = check(_load(args.file), config, args.file)
    if args.json:
        print(json.dumps(result))
    else:
        print(_table(result))
    return 0
