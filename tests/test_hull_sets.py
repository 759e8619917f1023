"""Hull sets (a mesh of several closed bodies, e.g. V-HACD output): the geometry is the outer surface of
their union (docs/objects.md, "Hull sets"); a single body is left exactly as it was."""
from __future__ import annotations

import logging
import sys

import numpy as np
import pytest
import trimesh

from vgrasp.objects import (ObjectGeometry, content_key, list_specs, mass_properties, prepare_object, process_mesh,
                            resolve_object, spec_for_mesh)
from vgrasp.objects import prepare as prepare_mod
from vgrasp.objects.mesh import (SEAM_GAP_M, _repaired, outer_surface, read_obj_groups, read_mesh, repair_mesh,
                                 scale_matrix, write_obj)

RHO = 1000.0  # kg/m³, any density: the tests compare masses with volumes


def _two_boxes(rng, overlap=True):
    """Two axis-aligned boxes (centres, sizes) m; the second overlaps the first (or not) at a seeded offset."""
    size_a = rng.uniform(0.03, 0.06, 3)
    size_b = rng.uniform(0.03, 0.06, 3)
    centre_a = np.zeros(3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    reach = (size_a + size_b) / 2
    # overlap: inside the sum of half sizes on every axis; else beyond it along the largest component
    offset = direction * reach * (rng.uniform(0.3, 0.7) if overlap else 1.0)
    if not overlap:
        k = int(np.argmax(np.abs(direction)))
        offset[k] = np.sign(direction[k]) * (reach[k] + 0.005)
    return (centre_a, size_a), (centre_a + offset, size_b)


def _box_mesh(centre, size):
    return trimesh.creation.box(size, transform=trimesh.transformations.translation_matrix(centre))


def _write_set(path, boxes):
    write_obj(path, [_box_mesh(c, s) for c, s in boxes])
    return path


def _inside_depth(points, centre, size):
    """(n,) how deep each point lies inside the box (m; ≤ 0 outside or on it)."""
    return np.min(size / 2 - np.abs(points - centre), axis=1)


def _overlap_volume(a, b):
    lo = np.maximum(a[0] - a[1] / 2, b[0] - b[1] / 2)
    hi = np.minimum(a[0] + a[1] / 2, b[0] + b[1] / 2)
    return float(np.prod(np.clip(hi - lo, 0, None)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_union_of_two_overlapping_boxes_is_their_outer_surface(tmp_path, seed):
    rng = np.random.default_rng(seed)
    a, b = _two_boxes(rng)
    path = _write_set(tmp_path / "pair.obj", [a, b])
    processed = process_mesh(path)
    assert processed.surface == "union" and processed.surface_note == ""
    mesh = processed.mesh
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert len(mesh.split(only_watertight=False)) == 1
    # no sample lies inside either box: the faces inside the other box are gone (on the raw set some
    # share of the samples lies up to several mm inside)
    pts, _ = trimesh.sample.sample_surface(mesh, 4000, seed=seed)
    assert _inside_depth(pts, *a).max() <= 1e-9 and _inside_depth(pts, *b).max() <= 1e-9
    raw_pts, _ = trimesh.sample.sample_surface(processed.bodies, 4000, seed=seed)
    assert max(_inside_depth(raw_pts, *a).max(), _inside_depth(raw_pts, *b).max()) > 1e-3
    # the union's volume counts the overlap once; the surface lies up to SEAM_GAP_M / 2 outside the
    # boxes, which adds at most its area times that
    exact = float(np.prod(a[1]) + np.prod(b[1])) - _overlap_volume(a, b)
    grown = mesh.area * SEAM_GAP_M / 2
    assert exact <= mesh.volume <= exact + grown
    props = mass_properties(mesh, RHO)
    assert RHO * exact <= props.mass <= RHO * (exact + grown)
    summed = mass_properties(processed.bodies, RHO).mass
    assert summed - props.mass > 0.9 * RHO * _overlap_volume(a, b)  # the raw set counts the overlap twice
    # the bodies are kept, as read, for the collision parts
    assert len(processed.bodies.split(only_watertight=False)) == 2


def test_geometry_and_cache_entry_use_the_union_and_collide_as_the_boxes(tmp_path):
    rng = np.random.default_rng(3)
    a, b = _two_boxes(rng)
    spec = spec_for_mesh(_write_set(tmp_path / "pair.obj", [a, b]))
    geom = ObjectGeometry.from_spec(spec)
    assert geom.surface == "union"
    union_props = mass_properties(geom.mesh, spec.material.density)
    np.testing.assert_allclose(geom.com, union_props.com)
    prepared = prepare_object(spec, cache_dir=tmp_path / "cache")
    assert prepared.surface == "union" and prepared.method == "mesh-parts" and prepared.n_parts == 2
    assert prepared.mass == pytest.approx(union_props.mass, rel=1e-12)
    stored = ObjectGeometry.from_prepared(prepared)
    assert stored.surface == "union"
    np.testing.assert_array_equal(stored.vertices, geom.vertices)
    np.testing.assert_array_equal(stored.faces, geom.faces)
    # the physics collides with the two boxes as they are (PyBullet: one convex hull per OBJ group)
    parts = read_obj_groups(prepared.directory / "collision.obj")
    np.testing.assert_allclose(sorted(p.volume for p in parts), sorted(float(np.prod(s)) for _, s in (a, b)),
                               rtol=1e-6)  # write_obj's 7 significant digits


@pytest.mark.parametrize("gap, bodies", [(0.4 * SEAM_GAP_M, 1), (20 * SEAM_GAP_M, 2)])
def test_seams_narrower_than_the_seam_gap_close(gap, bodies):
    """Two boxes side by side: a seam of 0.4 × SEAM_GAP_M closes, a 1 mm gap stays a gap."""
    left = _box_mesh((-0.0125 - gap / 2, 0.0, 0.0), (0.025, 0.03, 0.04))
    right = _box_mesh((0.0125 + gap / 2, 0.0, 0.0), (0.025, 0.03, 0.04))
    both = trimesh.util.concatenate([left, right])
    mesh, surface, note = outer_surface(both)
    assert surface == "union" and note == ""
    assert len(mesh.split(only_watertight=False)) == bodies
    # closed: no face across the seam faces the other box any more (the sides facing each other)
    facing = (np.abs(mesh.triangles_center[:, 0]) < gap / 2 + SEAM_GAP_M) & (np.abs(mesh.face_normals[:, 0]) > 0.99)
    assert facing.sum() == (0 if bodies == 1 else 4)


def test_without_manifold3d_the_bodies_stay_and_it_is_recorded(tmp_path, monkeypatch, caplog):
    rng = np.random.default_rng(4)
    path = _write_set(tmp_path / "pair.obj", list(_two_boxes(rng)))
    monkeypatch.setitem(sys.modules, "manifold3d", None)  # import fails as if it were not installed
    with caplog.at_level(logging.WARNING, logger="vgrasp.objects.mesh"):
        processed = process_mesh(path)
    assert processed.surface == "bodies" and "manifold3d" in processed.surface_note
    assert processed.bodies is None and len(processed.mesh.split(only_watertight=False)) == 2
    assert any("faces inside the solid" in r.getMessage() for r in caplog.records)
    assert ObjectGeometry.from_spec(spec_for_mesh(path)).surface == "bodies"
    # the cache key names the union engine, so installing manifold3d later rebuilds the entry
    assert prepare_mod._union_engine() == "none"
    without = content_key(spec_for_mesh(path), prepare_mod.DecompositionConfig())
    monkeypatch.undo()
    assert prepare_mod._union_engine().startswith("manifold3d ")
    assert content_key(spec_for_mesh(path), prepare_mod.DecompositionConfig()) != without


def test_a_failed_union_falls_back_to_the_bodies(monkeypatch):
    import manifold3d

    def refuse(*_args, **_kwargs):
        raise RuntimeError("refused")

    monkeypatch.setattr(manifold3d.Manifold, "batch_boolean", refuse)
    rng = np.random.default_rng(5)
    both = trimesh.util.concatenate([_box_mesh(c, s) for c, s in _two_boxes(rng)])
    mesh, surface, note = outer_surface(both)
    assert mesh is both and surface == "bodies" and "RuntimeError: refused" in note


def test_disjoint_bodies_keep_their_volume():
    rng = np.random.default_rng(6)
    a, b = _two_boxes(rng, overlap=False)
    both = trimesh.util.concatenate([_box_mesh(*a), _box_mesh(*b)])
    mesh, surface, _ = outer_surface(both)
    assert surface == "union" and len(mesh.split(only_watertight=False)) == 2
    exact = float(np.prod(a[1]) + np.prod(b[1]))
    assert exact <= mesh.volume <= exact + mesh.area * SEAM_GAP_M / 2


@pytest.mark.parametrize("spec", list_specs(), ids=lambda s: s.name)
def test_single_body_specs_are_untouched(spec):
    """Every shipped object is one body: process_mesh returns what repair alone makes, bit for bit."""
    processed = process_mesh(spec.mesh, spec.scale)
    assert processed.surface == "mesh" and processed.bodies is None
    mesh = read_mesh(spec.mesh)
    mesh.apply_transform(scale_matrix(spec.scale))
    repaired = repair_mesh(mesh, str(spec.mesh)).mesh
    np.testing.assert_array_equal(processed.mesh.vertices, repaired.vertices)
    np.testing.assert_array_equal(processed.mesh.faces, repaired.faces)
    same, surface, _ = outer_surface(repaired)
    assert same is repaired and surface == "mesh"


def test_pybullet_teddy_is_one_outer_surface():
    """teddy2_VHACD_CHs.obj: 15 hulls a few µm apart become one body with no face inside the solid."""
    spec = resolve_object("teddy")
    bodies = _repaired(spec.mesh, spec.scale).mesh
    assert len(bodies.split(only_watertight=False)) == 15
    geom = ObjectGeometry.from_spec(spec)
    assert geom.surface == "union" and len(geom.mesh.split(only_watertight=False)) == 1
    # the hulls tile the teddy (they hardly overlap): the union's volume is theirs, grown by the seam
    assert bodies.volume <= geom.mesh.volume <= bodies.volume + geom.mesh.area * SEAM_GAP_M / 2
    # a third of the hulls' faces' area lay inside the solid
    assert geom.mesh.area < 0.6 * bodies.area


@pytest.mark.slow
def test_pybullet_teddy_gets_placed_candidates():
    """On the raw hull set every placement solve failed (faces inside the solid); on its outer surface
    most indices are placed."""
    from vgrasp.geometry.candidates import CandidateGenerator
    from vgrasp.hand import default_hand

    gen = CandidateGenerator(ObjectGeometry.from_spec(resolve_object("teddy")), default_hand(), None, 0)
    sources = [c.source for c in (gen.candidate(i) for i in range(8)) if c is not None]
    assert sources.count("placed") >= 3


def test_a_degenerate_hull_grows_by_the_whole_growth():
    """A flat body (qhull refuses its hull's planes) grows by a ball: every point within ``grow`` of it
    is inside, so seams up to SEAM_GAP_M close there as they do between proper hulls."""
    import manifold3d

    from vgrasp.objects.mesh import ICOSAHEDRON_INRADIUS, _grown_hull, _unit_ball

    ico = trimesh.convex.convex_hull(_unit_ball())
    assert ICOSAHEDRON_INRADIUS == pytest.approx(np.min(np.einsum("ij,ij->i", ico.face_normals, ico.triangles_center)))
    grow = SEAM_GAP_M / 2
    square = np.array([[0, 0, 0], [0.02, 0, 0], [0.02, 0.02, 0], [0, 0.02, 0]], dtype=float)
    out = _grown_hull(manifold3d, square, grow).to_mesh64()
    from scipy.spatial import ConvexHull

    planes = ConvexHull(np.asarray(out.vert_properties)[:, :3]).equations  # the grown body is convex
    rng = np.random.default_rng(3)
    d = rng.normal(size=(400, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    probes = square[rng.integers(4, size=400)] + 0.999 * grow * d  # around the corners, the worst case
    probes = np.concatenate([probes, [[0.01, 0.01, 0.999 * grow], [0.01, 0.01, -0.999 * grow]]])
    # (a ray-cast inside test is unreliable on a 50 µm slab: the exact half-spaces instead)
    assert np.all(probes @ planes[:, :3].T + planes[:, 3] <= 1e-12)
