"""Generate the shipped object meshes, their convex parts and their specs into ``objects/``.

    python3 experiments/objects/make_meshes.py [--out objects] [--table]

Every concave object is built as the union of convex pieces; the same pieces are written as its
``<name>.parts.obj`` collision file (one ``o`` group per piece), so its decomposition is exact by
construction instead of V-HACD's approximation (docs/objects.md). Unions use trimesh's boolean
backend ``manifold3d`` (``pip install manifold3d``) — needed only to regenerate, not to use, the
shipped files. The output is deterministic.

Frames: metres; z = 0 is the surface the object stands on in its natural pose, x/y centred on its
footprint, except the gun (z = 0 at the grip's bottom, x forward along the barrel, y to its left).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import trimesh

from vgrasp.objects.materials import MATERIALS
from vgrasp.objects.mesh import mass_properties, write_obj
from vgrasp.units import mat_to_quat, normalize

ROOT = Path(__file__).resolve().parents[2]


# -- convex building blocks ---------------------------------------------------------------------
def hull(points) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    return hull(corners)


def ngon(r: float, n: int, z: float, phase: float = 0.0) -> np.ndarray:
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(n, z)], axis=1)


def tube(rings: list[np.ndarray]) -> trimesh.Trimesh:
    """A closed tube through point rings (each (k, 3), same k), capped at both ends."""
    k = len(rings[0])
    verts = np.vstack(rings + [rings[0].mean(axis=0)[None], rings[-1].mean(axis=0)[None]])
    faces = []
    for i in range(len(rings) - 1):
        for j in range(k):
            a, b = i * k + j, i * k + (j + 1) % k
            faces += [[a, b, b + k], [a, b + k, a + k]]
    c0, c1 = len(verts) - 2, len(verts) - 1
    last = (len(rings) - 1) * k
    for j in range(k):
        faces += [[c0, (j + 1) % k, j], [c1, last + j, last + (j + 1) % k]]
    m = trimesh.Trimesh(verts, np.asarray(faces), process=False)
    trimesh.repair.fix_normals(m)
    assert m.is_watertight and m.volume > 0
    return m


def union(parts) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(parts), engine="manifold")


# -- the objects ----------------------------------------------------------------------------------
def make_box():
    # 50 × 70 × 100 mm block (a small boxed item / wooden block); asymmetric so orientation matters.
    return box((-0.025, -0.035, 0.0), (0.025, 0.035, 0.10)), None, {}


def make_cylinder():
    # 66 mm × 120 mm: the size of a drinks can; 32 sides (faceting error 0.16 mm).
    n, r, h = 32, 0.033, 0.12
    return hull(np.vstack([ngon(r, n, 0.0), ngon(r, n, h)])), None, {}


def make_sphere():
    # 65 mm ball (a solid rubber ball the size of a tennis/lacrosse ball); icosphere level 2 = 162
    # vertices (SPEC §7: hull vertex count costs physics time; faceting error ~0.4 mm).
    m = trimesh.creation.icosphere(subdivisions=2, radius=0.0325)
    m.apply_translation((0, 0, 0.0325))
    return m, None, {}


def make_mug():
    # Stoneware mug: Ø 82 mm × 95 mm, 5 mm wall, 7 mm base, D-shaped handle leaving a 26 × 43 mm
    # finger opening. Pieces: 24 wall sectors + base disc + 10 handle segments.
    n, r_in, r_out, h, base = 24, 0.036, 0.041, 0.095, 0.007
    pieces = []
    for k in range(n):
        a0, a1 = 2 * np.pi * k / n, 2 * np.pi * (k + 1) / n
        pts = [[r * math.cos(a), r * math.sin(a), z] for r in (r_in, r_out) for a in (a0, a1) for z in (0.0, h)]
        pieces.append(hull(pts))
    pieces.append(hull(np.vstack([ngon(r_in, n, 0.0), ngon(r_in, n, base)])))
    cx, cz, big_r, small_r, ring_n, segs = 0.045, 0.052, 0.028, 0.006, 10, 10
    # handle ends stop 1.5 mm outside the cavity, inside the wall
    a_max = math.acos((r_in + 0.0015 - cx) / (big_r + small_r))
    rings = []
    for a in np.linspace(-a_max, a_max, segs + 1):
        radial = np.array([math.cos(a), 0.0, math.sin(a)])
        centre = np.array([cx, 0.0, cz]) + big_r * radial
        b = 2 * np.pi * np.arange(ring_n) / ring_n
        rings.append(centre + small_r * (np.cos(b)[:, None] * radial + np.sin(b)[:, None] * np.array([0, 1.0, 0])))
    handle = [hull(np.vstack([rings[i], rings[i + 1]])) for i in range(segs)]
    assert min(p.vertices[:, 0].min() for p in handle) > r_in, "handle must not reach into the cavity"
    pieces += handle
    # The mesh: (outer prism ∪ handle tube) − cavity. (A union of the face-sharing pieces leaves
    # coincident vertices that break vertex merging.)
    outer = hull(np.vstack([ngon(r_out, n, 0.0), ngon(r_out, n, h)]))
    cavity = hull(np.vstack([ngon(r_in, n, base), ngon(r_in, n, h + 0.01)]))
    body = trimesh.boolean.difference([union([outer, tube(rings)]), cavity], engine="manifold")
    return body, pieces, {}


def make_pepper_shaker():
    # Turned beech shaker: Ø 40 mm foot, 31 mm waist, Ø 38 mm shoulder, domed top, 96 mm tall.
    # Pieces: one frustum per profile step (24 sides).
    n = 24
    profile = [(0.019, 0.0), (0.020, 0.004), (0.020, 0.012), (0.017, 0.030), (0.0155, 0.045), (0.017, 0.060),
               (0.019, 0.072), (0.019, 0.080), (0.016, 0.088), (0.010, 0.094), (0.004, 0.096)]
    pieces = [hull(np.vstack([ngon(r0, n, z0), ngon(r1, n, z1)]))
              for (r0, z0), (r1, z1) in zip(profile[:-1], profile[1:])]
    return union(pieces), pieces, {}


def make_gun():
    # Pistol-shaped tool (no moving parts), x forward, z up, y left; z = 0 at the grip's bottom.
    # Slide 190 × 25 × 34 mm, frame, 78 mm grip raked ~20° (30 mm wide), trigger guard with a
    # 50 × 23 mm opening, trigger blade.
    pieces = [
        box((-0.025, -0.0125, 0.088), (0.165, 0.0125, 0.122)),   # slide
        box((-0.020, -0.011, 0.074), (0.135, 0.011, 0.090)),     # frame / dust cover
        hull([[x, y, z] for (x, z) in ((-0.047, 0.0), (0.003, 0.0), (-0.025, 0.078), (0.030, 0.078))
              for y in (-0.015, 0.015)]),                           # grip
        box((0.0, -0.006, 0.044), (0.078, 0.006, 0.051)),         # trigger guard, bottom bar
        box((0.072, -0.006, 0.044), (0.078, 0.006, 0.078)),       # trigger guard, front post
        hull([[x, y, z] for (x, z) in ((0.040, 0.075), (0.046, 0.075), (0.036, 0.056), (0.041, 0.056))
              for y in (-0.003, 0.003)]),                           # trigger
    ]
    grip_bottom, grip_top = np.array([-0.022, 0.0, 0.0]), np.array([0.0025, 0.0, 0.078])
    z = normalize(grip_top - grip_bottom)
    x = normalize(np.array([1.0, 0, 0]) - z[0] * z)
    frame = np.stack([x, np.cross(z, x), z], axis=1)
    tool = {
        "muzzle": [0.165, 0.0, 0.108],        # centre of the slide's front face, bore height
        "barrel_axis": [1.0, 0.0, 0.0],
        "grip_position": ((grip_bottom + grip_top) / 2).round(6).tolist(),
        "grip_orientation": mat_to_quat(frame).round(9).tolist(),
    }
    return union(pieces), pieces, {"tool": tool}


def make_tray():
    # Polypropylene serving tray 260 × 180 × 25 mm, 6 mm walls, 5 mm floor.
    hx, hy, h, w, f = 0.13, 0.09, 0.025, 0.006, 0.005
    pieces = [
        box((-hx, -hy, 0.0), (hx, hy, f)),
        box((-hx, hy - w, 0.0), (hx, hy, h)), box((-hx, -hy, 0.0), (hx, -hy + w, h)),
        box((hx - w, -hy, 0.0), (hx, hy, h)), box((-hx, -hy, 0.0), (-hx + w, hy, h)),
    ]
    return union(pieces), pieces, {}


def make_target_board():
    # Plywood board 120 × 120 × 12 mm standing on a 120 × 80 × 12 mm foot with two braces behind.
    # The paper target (SPEC §4: 10 rings, 2 mm pitch, 40 mm across) faces −y at 72 mm height.
    pieces = [
        box((-0.06, -0.006, 0.012), (0.06, 0.006, 0.132)),
        box((-0.06, -0.03, 0.0), (0.06, 0.05, 0.012)),
    ]
    for xc in (-0.04, 0.04):
        pieces.append(hull([[x, y, z] for x in (xc - 0.005, xc + 0.005)
                            for (y, z) in ((0.006, 0.012), (0.045, 0.012), (0.006, 0.07))]))
    target = {"centre": [0.0, -0.006, 0.072], "normal": [0.0, -1.0, 0.0], "up": [0.0, 0.0, 1.0]}
    return union(pieces), pieces, {"target": target}


# name -> (builder, material (name, friction, restitution, density, source comment), notes)
#: Effective density of the gun: a real full-size polymer-frame pistol weighs about 0.6–0.9 kg
#: (empty to loaded); this solid mesh is given 0.70 kg.
GUN_MASS_KG = 0.70

OBJECTS = {
    "box": (make_box, "wood", "50 x 70 x 100 mm pine block"),
    "cylinder": (make_cylinder, "abs_plastic", "66 x 120 mm solid ABS cylinder (drinks-can size)"),
    "sphere": (make_sphere, "rubber", "65 mm solid rubber ball"),
    "mug": (make_mug, "ceramic", "stoneware mug, 82 mm x 95 mm, 5 mm wall, D handle"),
    "pepper_shaker": (make_pepper_shaker, "beech", "turned beech pepper shaker, 40 x 96 mm, solid"),
    "gun": (make_gun, None, "pistol-shaped tool for the shooting task; see [tool]"),
    "tray": (make_tray, "polypropylene", "260 x 180 x 25 mm serving tray"),
    "target_board": (make_target_board, "plywood", "plywood target stand; paper 10-ring target on the -y face"),
}


def _fmt(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(round(v, 9))
    return repr(v)


def spec_text(name: str, mesh: trimesh.Trimesh, has_parts: bool, material: str | None, notes: str, extra: dict
              ) -> str:
    lines = [f"# {name}: generated by experiments/objects/make_meshes.py — edit that script, not this file.",
             f'name = "{name}"', f'mesh = "{name}.obj"']
    if has_parts:
        lines.append(f'collision = "{name}.parts.obj"   # exact convex pieces the mesh was built from')
    lines += ["scale = 1.0", f'notes = "{notes}"', "", "[material]"]
    if material is not None:
        m = MATERIALS[material]
        lines += [f"# the \"{material}\" row of vgrasp/objects/materials.py (sources cited there)",
                  f'name = "{m.name}"', f"friction = {m.friction}", f"restitution = {m.restitution}",
                  f"density = {m.density}"]
    else:
        volume = float(mesh.volume)
        density = round(GUN_MASS_KG / volume)
        lines += ["# effective density: a full-size polymer-frame pistol weighs ~0.6-0.9 kg (empty to loaded);",
                  f"# this solid mesh ({volume * 1e6:.1f} cm3) is given {GUN_MASS_KG} kg. mu: skin on a textured",
                  "# polymer grip, upper part of the Derler & Gerhardt (2012) range (see materials.py).",
                  'name = "gun_polymer"', "friction = 0.6", "restitution = 0.3", f"density = {float(density)}"]
    if "tool" in extra:
        t = extra["tool"]
        lines += ["", "[tool]", "# object frame, metres; grip_frame axes: x forward, z up the grip, y = z x x",
                  f"muzzle = {_fmt(t['muzzle'])}", f"barrel_axis = {_fmt(t['barrel_axis'])}",
                  f"grip_frame = {{ position = {_fmt(t['grip_position'])}, "
                  f"orientation = {_fmt(t['grip_orientation'])} }}"]
    if "target" in extra:
        t = extra["target"]
        lines += ["", "[target]", "# SPEC §4 rings (2 mm pitch, 10 rings) centred here, facing -y",
                  f"centre = {_fmt(t['centre'])}", f"normal = {_fmt(t['normal'])}", f"up = {_fmt(t['up'])}"]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "objects")
    ap.add_argument("--table", action="store_true", help="print a markdown table of the objects")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, (build, material, notes) in OBJECTS.items():
        mesh, pieces, extra = build()
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, name
        assert len(mesh.split(only_watertight=False)) == 1, f"{name}: union is not one body"
        assert len(mesh.faces) <= 2000, f"{name}: {len(mesh.faces)} faces"
        write_obj(args.out / f"{name}.obj", [mesh])
        if pieces is not None:
            write_obj(args.out / f"{name}.parts.obj", pieces)
        text = spec_text(name, mesh, pieces is not None, material, notes, extra)
        (args.out / f"{name}.toml").write_text(text, encoding="utf-8")
        density = MATERIALS[material].density if material else round(GUN_MASS_KG / mesh.volume)
        mp = mass_properties(mesh, density)
        ext = mesh.extents * 1000
        rows.append(f"| `{name}` | {ext[0]:.0f} × {ext[1]:.0f} × {ext[2]:.0f} | {material or 'gun_polymer'} | "
                    f"{mp.mass * 1000:.0f} | {len(mesh.faces)} | {len(pieces) if pieces else 'hull'} |")
    if args.table:
        print("| name | size x × y × z (mm) | material | mass (g) | faces | collision parts |")
        print("|---|---|---|---|---|---|")
        print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
