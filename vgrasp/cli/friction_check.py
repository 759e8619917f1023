"""``vgrasp friction-check``: the project's own hand on the two canonical Coulomb tests, and the
rules judged on them (docs/physics_truth.md)."""
from __future__ import annotations

import sys

from ..config import PRESETS
from . import policy
from ._common import print_json


def register(sub) -> None:
    from ..sim.squeeze import MAX_SQUEEZE_N
    from ..validate.friction_check import (ALPHA_MAX_DEG, BELOW, DEFAULT_ALPHAS_DEG, DEFAULT_MASSES_KG, LOAD_OBJECTS,
                                           MASS_MAX_KG, MAX_OFFSET_M, TESTS)

    offset_max_mm = MAX_OFFSET_M * 1000  # the torsion test's centre-of-mass offsets: the library's Case bound

    p = sub.add_parser(
        "friction-check",
        help="the hand's two pads on the Coulomb load and wedge tests: physical critical μ vs theory, "
        "and the rules' verdicts on both sides of it",
        description="The thumb and index pads of the ground-truth hand squeeze a test object with the "
        "commanded force (the hand rigid at a solved pinch, the pads force-controlled). load: a "
        "shipped primitive, support removed, gravity the load: μ_theory = m·g / ΣN with ΣN the "
        "measured pad forces. wedge: a prism whose faces lean by α, gravity off: μ_theory = tan α. "
        "The physical critical μ is bisected on the object's μ to ±1%, and the rules judge the "
        f"measured contacts at {BELOW:g}× and {2 - BELOW:g}× of it (they must reject, then accept). "
        f"Defaults: load on {', '.join(LOAD_OBJECTS)} at {', '.join(f'{m:g}' for m in DEFAULT_MASSES_KG)} kg "
        f"and wedges at {', '.join(f'{a:g}' for a in DEFAULT_ALPHAS_DEG)}°, all at 5 N. Giving --object or "
        "--mass runs load on every object × mass; --alpha and --mass make the wedges (α × mass); "
        "--squeeze multiplies every case. torsion (only when asked: --test torsion or --offset): a "
        "primitive whose centre of mass is d off the pinch line, gravity the load, lateral μ high: "
        "only the pads' spinning friction γ holds it, γ_theory = m·g·d / ΣN, bisected on the object's "
        "γ (default 0.1 kg, 10 mm, each primitive); the rules judge it with the wrench LP's soft "
        "fingers and the torque rule at γ.",
    )
    policy.add_json(p, '{"cases": [{"test", "object", "alpha_deg" (null but for wedges), "mass_kg", "squeeze_n", '
                    '"measured_normal_n": [N per pad], "mu_theory", "mu_physical", "ratio" (mu_physical / mu_theory), '
                    '"rules": {"below", "above"} (the verdicts at 0.9x and 1.1x), ...}], "worst_ratio_dev" (max |ratio - 1|)}')
    p.add_argument("--object", nargs="+", choices=LOAD_OBJECTS, metavar="NAME",
                   help=f"load-test objects ({', '.join(LOAD_OBJECTS)})")
    p.add_argument("--alpha", nargs="+", metavar="DEG",
                   type=policy.number(0.0, ALPHA_MAX_DEG, open_min=True),
                   help=f"wedge face angles, degrees in (0, {ALPHA_MAX_DEG:g}] (the issue's range 10–40)")
    p.add_argument("--mass", nargs="+", metavar="KG", type=policy.number(0.0, MASS_MAX_KG, open_min=True),
                   help=f"object masses, kg in (0, {MASS_MAX_KG:g}]")
    p.add_argument("--squeeze", nargs="+", metavar="N", type=policy.number(0.0, MAX_SQUEEZE_N, open_min=True),
                   help=f"commanded force per pad, N in (0, {MAX_SQUEEZE_N:g}] (default 5, the rules' finger_force; "
                   "the pads are measured to press the command up to that)")
    p.add_argument("--test", nargs="+", choices=TESTS, metavar="TEST",
                   help=f"which tests to run ({', '.join(TESTS)}; default load and wedge, or torsion alone "
                   "with --offset)")
    p.add_argument("--offset", nargs="+", metavar="MM", type=policy.number(0.0, offset_max_mm, open_min=True),
                   help=f"torsion: centre-of-mass offsets from the pinch line, mm in (0, {offset_max_mm:g}] "
                   "(adds the torsion test)")
    policy.add_config(p, "the rules' GraspConfig (default: the engine's default configuration)", PRESETS)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..config import GraspConfig, load_config
    from ..hand import default_hand
    from ..validate.friction_check import default_cases, friction_check

    rules = load_config(args.config) if args.config else GraspConfig()
    offsets = None if args.offset is None else [v / 1000.0 for v in args.offset]
    cases = default_cases(args.object, args.alpha, args.mass, args.squeeze, offsets, args.test)
    show = not args.json and sys.stderr.isatty()

    def on_case(i, n):
        if show:
            print(f"\rfriction-check: case {i}/{n}", end="", file=sys.stderr, flush=True)

    out = friction_check(default_hand("right"), cases, rules, on_case=on_case)
    if show:
        print(file=sys.stderr)
    if args.json:
        print_json(out)
        return 0
    print(f"{'test':6} {'object':9} {'α°':>5} {'kg':>5} {'N':>5} {'measured N':>15} {'μ theory':>9} "
          f"{'μ physical':>10} {'ratio':>7}  rules below/above ({rules.angle_mode})  friction mode"
          + ("\n(torsion: the α column is the centre-of-mass offset, μ is the spinning friction γ in mm)"
             if any(c["test"] == "torsion" for c in out["cases"]) else ""))
    for c in out["cases"]:
        a = "" if c["alpha_deg"] is None else f"{c['alpha_deg']:g}"
        meas = "/".join(f"{v:.2f}" for v in c["measured_normal_n"])
        r, fm = c["rules"], c["rules_by_angle_mode"]["friction"]

        def v(x):
            return "accept" if x else "reject"

        if c["test"] == "torsion":  # γ in mm, the offset in the α column
            a = f"{c['offset_m'] * 1000:g}mm"
            theory, physical = c["torsion_theory_m"] * 1000, c["torsion_physical_m"] * 1000
        else:
            theory, physical = c["mu_theory"], c["mu_physical"]
        print(f"{c['test']:6} {c['object']:9} {a:>5} {c['mass_kg']:>5g} {c['squeeze_n']:>5g} {meas:>15} "
              f"{theory:>9.4f} {physical:>10.4f} {c['ratio']:>7.4f}  "
              f"{v(r['below'])}/{v(r['above'])}{'' if c['rules_right'] else ' WRONG'}"
              f"{'':14}{v(fm['below'])}/{v(fm['above'])}")
    print(f"worst |ratio − 1| = {out['worst_ratio_dev']:.4f}; rules right on every case: "
          f"{'yes' if out['rules_right'] else 'no'} ({rules.angle_mode} mode), "
          f"{'yes' if out['rules_right_by_angle_mode']['friction'] else 'no'} (friction mode)")
    return 0
