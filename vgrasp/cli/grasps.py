"""``vgrasp grasps OBJECT``: grasp candidates on a mesh, the rule verdict of each and whether physics agrees."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..config import MAX_FINGER_FORCE_N, MAX_FRICTION, PAD_TORSIONS, PAIRINGS, PRESETS
from ..errors import InputError
from ..sim.squeeze import MAX_SQUEEZE_N
from . import policy
from ._common import print_json, progress

#: Pictures drawn of accepted and of rejected candidates (each).
PICTURES_EACH = 3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "grasps",
        help="grasp candidates on an object: rule verdicts with explain records vs a physics ground truth",
        description="Sample grasp candidates on OBJECT (a shipped name such as box or mug, a pybullet_data name, "
        "or a mesh/URDF/spec path), close the fingers kinematically until contact, evaluate the grasp rules on the "
        "geometry-only contacts, and run each candidate in physics (friction-only hand, support removed, gravity "
        "hold and shakes) as the ground truth. Prints the summary; --out DIR gets candidates.jsonl (per candidate "
        "the pose, contacts, explain record and physics outcome), summary.json and pictures.",
    )
    p.add_argument("object", metavar="OBJECT", help="object name or path")
    p.add_argument("--n", type=policy.count(1), default=200, help="candidate indices to try (default 200)")
    policy.add_seed(p, 0, "candidate RNG seed")
    p.add_argument("--out", metavar="DIR", help="write candidates.jsonl, summary.json and pictures here; an earlier "
                   "output of this command there is replaced as a whole; any other non-empty folder is refused "
                   "unless --fresh")
    p.add_argument("--fresh", action="store_true", help="clear --out first")
    p.add_argument("--poses", metavar="FILE", type=policy.input_file,
                   help="evaluate these hand poses instead of sampling: a candidates file (JSON lines written by "
                   "this command) or a recording (Leap or own format; the object is placed at --object-position)")
    p.add_argument("--object-position", type=policy.number(), nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="where the object is in a recording's world, m (default 0 0 0.2)")
    p.add_argument("--every", type=policy.count(1), default=1, help="with a recording: use every N-th frame (default 1)")
    policy.add_config(p, "a GraspConfig (flags override it)", PRESETS)
    p.add_argument("--angle", type=policy.number(0, 180), metavar="DEG", help="Rule 2 threshold θ in degrees")
    p.add_argument("--pairing", choices=PAIRINGS, help="Rule 2 pairing (default opposition)")
    p.add_argument("--friction", type=policy.number(0, MAX_FRICTION), metavar="MU",
                   help="rule friction μ (default: the material's rule override, else its μ)")
    p.add_argument("--finger-force", type=policy.number(0, MAX_FINGER_FORCE_N, open_min=True), metavar="N",
                   help="the rules' normal force per finger, N (default 5, or the config's); the physics pads "
                   "press it too unless --squeeze")
    p.add_argument("--physics-friction", type=policy.number(0, MAX_FRICTION), metavar="MU",
                   help="μ in physics (default: the material's μ)")
    p.add_argument("--squeeze", type=policy.number(0, MAX_SQUEEZE_N, open_min=True), metavar="N",
                   help=f"the ground truth's commanded normal force per pad, N in (0, {MAX_SQUEEZE_N:g}] (the pads "
                   "are measured to press the command up to that; default: the rules' finger force, so the rules "
                   "and the physics press alike; 5 unless --finger-force or --config says otherwise)")
    p.add_argument("--no-physics", action="store_true", help="rules only (no ground truth)")
    p.add_argument("--pad-torsion", choices=PAD_TORSIONS, default=None,
                   help="the ground truth's pads: soft fingers resisting (2/3)·μ·N·a about their normals, or "
                   "point contacts (default: TruthProtocol's, docs/physics_truth.md)")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"object", "candidates", "accepted", "stable", "agreement", '
                   '"precision", "recall", "f1", "force_closure", "force_closure_stable", ...}; force_closure counts '
                   'candidates whose contact set is force-closure at the physics μ, force_closure_stable those of them '
                   'stable in physics')
    p.set_defaults(func=run)


def _base_config(args):
    """The ``--config`` GraspConfig (or the defaults), read once; a bad file is one line."""
    from ..config import GraspConfig, load_config

    try:
        return load_config(args.config) if args.config else GraspConfig()
    except ValueError as e:
        raise InputError(str(e)) from None


def _config(args, base, material):
    try:
        ov = {"friction": material.friction, **material.rule_overrides()}
        cfg = base.with_materials({material.name: ov}) if material.name not in base.materials else base
        return cfg.override(angle_deg=args.angle, pairing=args.pairing, friction=args.friction,
                            finger_force=args.finger_force)
    except ValueError as e:
        raise InputError(str(e)) from None


#: How far a saved candidate's joint angle may lie outside the hand model's limits (rad): round-off
#: of a file written by this tool, not a pose the hand cannot take.
LIMIT_SLACK_RAD = 1e-6


def _check_limits(cands, model, path) -> None:
    """Refuse a candidates file whose angles the hand cannot take (a recording's are clamped; a
    file's are the grasp as it is judged and simulated, so they are not)."""
    lim = np.asarray(model.limits)  # (5, 4, 2)
    for c in cands:
        q = np.asarray(c.angles)
        bad = np.argwhere((q < lim[..., 0] - LIMIT_SLACK_RAD) | (q > lim[..., 1] + LIMIT_SLACK_RAD))
        if len(bad):
            f, j = (int(x) for x in bad[0])
            raise InputError(f"{path}: candidate {c.index}: joint {j} of finger {f} is {q[f, j]:.4g} rad, outside the "
                             f"hand's limits [{lim[f, j, 0]:.4g}, {lim[f, j, 1]:.4g}]")


def _squeeze(args, base) -> float:
    """The physics pads' force: ``--squeeze``, else the rules' finger force (``--finger-force``, else
    the config's), so the rules and the physics judge the same premise (docs/tuning.md)."""
    if args.squeeze is not None:
        return float(args.squeeze)
    force = float(args.finger_force if args.finger_force is not None else base.finger_force)
    if force > MAX_SQUEEZE_N and not args.no_physics:
        raise InputError(f"the physics pads press the rules' finger force, {force:g} N, and are measured to press "
                         f"up to {MAX_SQUEEZE_N:g} N; give --squeeze N (at most {MAX_SQUEEZE_N:g}) or --no-physics")
    return force


def run(args) -> int:
    from ..geometry.candidates import candidates_from_recording, load_candidates, save_candidates
    from ..geometry.closure import contact_closure
    from ..rules import ObjectProps, evaluate
    from ..validate.metrics import agreement
    from ..validate.pipeline import MATERIAL, Pipeline

    out = policy.out_dir(args.out, "grasps", fresh=args.fresh)  # checked before any work
    from ..validate.physics_truth import TruthProtocol

    base = _base_config(args)
    squeeze = _squeeze(args, base)
    protocol = TruthProtocol(squeeze_n=squeeze, **({} if args.pad_torsion is None else {"pad_torsion": args.pad_torsion}))
    pipe = Pipeline(protocol=protocol, seed=args.seed)
    try:
        try:
            obj = pipe.object(args.object)
        except ValueError as e:
            raise InputError(f"{args.object}: {e}") from None
        cfg = _config(args, base, obj.spec.material)
        props = ObjectProps(obj.mass, None, obj.material, tuple(obj.geometry.com.tolist()))
        label = MATERIAL if args.physics_friction is None else args.physics_friction

        if args.poses:
            path = Path(args.poses)
            head = path.read_text(encoding="utf-8", errors="replace")[:200]
            if '"vgrasp-candidates"' in head:
                cands = load_candidates(path)
                _check_limits(cands, pipe.model, path)
            else:
                pos = args.object_position if args.object_position is not None else (0.0, 0.0, 0.2)
                cands = candidates_from_recording(path, pipe.model, obj.spec.name, pos, every=args.every,
                                                  geometry=obj.geometry)
            items = [("cand", c) for c in cands]
        else:
            items = [("index", i) for i in range(args.n)]

        records = []
        with progress(f"grasps {obj.spec.name}", enabled=not args.json) as update:
            for k, (kind, it) in enumerate(items):
                cand = obj.generator.candidate(it) if kind == "index" else it
                if cand is None:
                    update(k + 1, len(items))
                    continue
                rec = pipe.run_candidate(args.object, cand, (label,), physics=not args.no_physics)
                from ..geometry.fcl_contacts import finger_contacts_from_dict

                ex = evaluate(finger_contacts_from_dict(rec["contacts"]), props, cfg)
                links = obj.generator.contacts.link_contacts(cand.angles, cand.palm_position, cand.palm2world)
                rec["force_closure"] = contact_closure(links, obj.physics_friction(label), obj.geometry.com).to_dict()
                rec["rules"] = ex.to_dict()
                rec["accepted"] = bool(ex.grasped)
                key = next(iter(rec["truth"]), None)
                rec["stable"] = None if key is None else bool(rec["truth"][key]["stable"])
                records.append(rec)
                update(k + 1, len(items))
    finally:
        pipe.close()

    acc = np.array([r["accepted"] for r in records], dtype=bool)
    closure = np.array([r["force_closure"]["closure"] for r in records], dtype=bool)
    summary = {"object": obj.spec.name, "candidates": len(records), "accepted": int(acc.sum()),
               "force_closure": int(closure.sum())}
    if args.no_physics:
        summary.update({"stable": None, "force_closure_stable": None, "agreement": None, "precision": None, "recall": None, "f1": None})
    else:
        st = np.array([r["stable"] for r in records], dtype=bool)
        a = agreement(acc, st)
        summary.update({"stable": int(st.sum()), "force_closure_stable": int((st & closure).sum()),
                        "agreement": float(np.mean(acc == st)) if len(records) else 0.0,
                        "precision": float(a.precision[0]), "recall": float(a.recall[0]), "f1": float(a.f1[0])})
    summary.update({"material": obj.material, "mass_kg": obj.mass, "surface": obj.geometry.surface, "tried": len(items),
                    "rules": {"angle_deg": cfg.material_values(obj.material)[0], "pairing": cfg.pairing,
                              "friction": cfg.material_values(obj.material)[1], "finger_force": cfg.finger_force},
                    "physics_friction": obj.physics_friction(label), "seed": args.seed,
                    "squeeze_n": None if args.no_physics else squeeze})
    if out is not None:
        with out.file("candidates.jsonl").open("w") as fh:
            for r in records:
                fh.write(json.dumps(r) + "\n")
        from ..geometry.candidates import GraspCandidate

        save_candidates(out.file("poses.jsonl"), [GraspCandidate.from_dict(r["candidate"]) for r in records],
                        {"object": obj.spec.name, "seed": args.seed})
        summary["pictures"] = _pictures(out.stage, obj, records, pipe)
        if records:  # every candidate browsable: docs/view.md
            from ..view.export import candidates_kept, export_html

            kept = candidates_kept(obj.spec.name, obj.geometry.vertices, obj.geometry.faces, records, pipe.model)
            out.file("view.html").write_text(export_html(kept, title=f"vgrasp grasps {obj.spec.name}"), encoding="utf-8")
            summary["view"] = "view.html"
        out.write_text("summary.json", json.dumps(summary, indent=1) + "\n")
        out.commit()
        summary["out"] = str(out.path)
    if args.json:
        print_json(summary)
        return 0
    surface = "" if obj.geometry.surface == "mesh" else f", surface: {obj.geometry.surface} (docs/objects.md)"
    pressed = "" if args.no_physics else f", physics pads {squeeze:g} N"
    print(f"{obj.spec.name} ({obj.material}, {obj.mass * 1000:.0f} g{surface}{pressed}): {summary['candidates']} candidates "
          f"of {len(items)} tried, {summary['accepted']} accepted by the rules"
          + f", {summary['force_closure']} force-closure"
          + ("" if args.no_physics else
             f", {summary['stable']} physically stable ({summary['force_closure_stable']} of the force-closure ones); agreement {summary['agreement']:.3f}, precision "
             f"{summary['precision']:.3f}, recall {summary['recall']:.3f}, F1 {summary['f1']:.3f}"))
    for r in records[:10]:
        reasons = "; ".join(r["rules"]["reasons"][:2])
        phys = "" if r["stable"] is None else (" physics: stable" if r["stable"] else
                                                f" physics: failed in {r['truth'][next(iter(r['truth']))]['failed_phase']}")
        print(f"  #{r['index']:>4} {'ACCEPT' if r['accepted'] else 'reject'} ({reasons}).{phys}")
    if len(records) > 10:
        print(f"  ... {len(records) - 10} more" + (f" in {args.out}/candidates.jsonl" if args.out else ""))
    return 0


def _pictures(out: Path, obj, records: list, pipe) -> list[str]:
    """Draw up to PICTURES_EACH accepted and rejected candidates."""
    from ..geometry.candidates import GraspCandidate
    from ..validate.plots import grasp_picture

    names = []
    model = pipe.model
    for accepted in (True, False):
        chosen = [r for r in records if r["accepted"] == accepted][:PICTURES_EACH]
        for r in chosen:
            c = GraspCandidate.from_dict(r["candidate"])
            pts = model.fk_world(c.angles, c.palm_position, c.palm2world)
            segs = np.concatenate([pts[:, k:k + 2] for k in range(3)], axis=0)
            radii = np.repeat([f.radius for f in model.fingers], 3)
            he, hc = model.palm_half_extents, model.palm_box_center
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * he + hc
            corners = corners @ c.palm2world.T + c.palm_position
            con = r["contacts"]
            pts_c = np.array(con["points"]).reshape(-1, 3)
            nrm_c = np.array(con["normals"]).reshape(-1, 3)
            if con.get("palm"):
                pts_c = np.vstack([pts_c, con["palm"]["point"]])
                nrm_c = np.vstack([nrm_c, con["palm"]["normal"]])
            verdict = "accepted" if accepted else "rejected"
            phys = "" if r["stable"] is None else (", stable" if r["stable"] else ", not stable")
            name = f"grasp_{r['index']:04d}_{verdict}.png"
            grasp_picture(out / name, obj.geometry.vertices, obj.geometry.faces, segs, radii, corners, pts_c, nrm_c,
                          f"#{r['index']} {verdict}{phys}: {', '.join(con['fingers']) or 'no finger'}")
            names.append(name)
    return names
