"""Measure object preparation, cache hits, loading, and V-HACD quality on the mug.

    python3 experiments/objects/measure.py

Prints one line per object (cold prepare, cache hit, loadURDF) and, for V-HACD at two resolutions,
the time, hull count and the share of the mug's cavity volume that ends up inside some hull
(4,000 seeded random points in the cavity). Numbers are quoted in docs/objects.md.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import vgrasp.objects as o
from vgrasp.objects.mesh import read_obj_groups
from vgrasp.sim import Sim

#: The mug's cavity (experiments/objects/make_meshes.py): inner radius, base thickness, rim height.
MUG_R_IN, MUG_BASE, MUG_H = 0.036, 0.007, 0.095


def cavity_filled(hulls, n=4000, seed=0) -> float:
    rng = np.random.default_rng(seed)
    r = MUG_R_IN * np.sqrt(rng.random(n))
    t = rng.random(n) * 2 * np.pi
    z = MUG_BASE + rng.random(n) * (MUG_H - MUG_BASE)
    pts = np.c_[r * np.cos(t), r * np.sin(t), z]
    inside = np.zeros(n, bool)
    for h in hulls:
        h = h.convex_hull
        off = np.einsum("pfk,fk->pf", pts[:, None, :] - h.triangles[None, :, 0, :], h.face_normals)
        inside |= np.all(off <= 0, axis=1)
    return float(inside.mean())


def main() -> int:
    d = Path(tempfile.mkdtemp())
    names = [s.name for s in o.list_specs()] + ["duck", "teddy", "bunny", "random_urdfs/000"]
    with Sim() as sim:
        for name in names:
            spec = o.resolve_object(name)
            t = time.perf_counter()
            p = o.prepare_object(spec, sim=sim, cache_dir=d)
            cold = time.perf_counter() - t
            t = time.perf_counter()
            o.prepare_object(spec, sim=sim, cache_dir=d)
            hit = time.perf_counter() - t
            t = time.perf_counter()
            o.load_object(sim, spec, (0, 0, 1), cache_dir=d)
            load = time.perf_counter() - t
            print(f"{name:16s} cold {cold * 1e3:7.1f} ms  hit {hit * 1e3:5.2f} ms  load {load * 1e3:5.2f} ms  "
                  f"{p.method:10s} parts {p.n_parts:3d}  mass {p.mass * 1e3:6.1f} g  faces {p.n_faces}")
        src = d / "mug_user.obj"
        shutil.copy(o.resolve_object("mug").mesh, src)
        for cfg in (o.DecompositionConfig(), o.DecompositionConfig(resolution=400_000)):
            t = time.perf_counter()
            p = o.prepare_object(o.spec_for_mesh(src), sim=sim, cache_dir=d, decomposition=cfg)
            dt = time.perf_counter() - t
            filled = cavity_filled(read_obj_groups(p.directory / "collision.obj"))
            print(f"vhacd mug resolution {cfg.resolution}: {dt:.2f} s, {p.n_parts} hulls, "
                  f"cavity filled {filled * 100:.1f} %")
    shutil.rmtree(d, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
