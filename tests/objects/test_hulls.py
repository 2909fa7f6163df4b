"""Mesh piece -> convex hulls: classification (drop / thicken / convex / CoACD), vertex caps, the on-disk cache."""

from __future__ import annotations

import numpy as np
import pytest

import coacd
from gamma_jax.objects import hull_cache, hull_geometry
from gamma_jax.objects.hull_cache import CoacdParams
from gamma_jax.objects.concavity import concavity, point_triangle_distance
from gamma_jax.objects.hull_geometry import weld
from gamma_jax.objects.hulls import HullParams, piece_hulls


def box_mesh(size=(0.3, 0.2, 0.1), centre=(0.0, 0.0, 0.0)):
    half = np.asarray(size) / 2
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * half + centre
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def prism_mesh(polygon, triangles, height):
    """A closed prism over a 2-D polygon (counter-clockwise) with the given triangulation."""
    poly = np.asarray(polygon, float)
    n = len(poly)
    v = np.concatenate([np.c_[poly, np.zeros(n)], np.c_[poly, np.full(n, height)]])
    faces = [(a, c, b) for a, b, c in triangles] + [(a + n, b + n, c + n) for a, b, c in triangles]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    return v, np.asarray(faces)


def l_mesh(scale=0.1):
    """An L-shaped slab 0.2 x 0.2 x 0.05: concave, 12 vertices (CoACD takes ~0.3 s on it)."""
    poly = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float) * scale
    return prism_mesh(poly, [(0, i, i + 1) for i in range(1, 5)], 0.05)


def signed_volume(hull):
    tri = hull.vertices[hull.faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6)


@pytest.fixture
def no_coacd(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("CoACD must not run here")

    monkeypatch.setattr(coacd, "run_coacd", refuse)


def test_weld_merges_duplicated_vertices_and_drops_degenerate_faces():
    v, f = box_mesh()
    split_v = v[f.reshape(-1)]  # every face with its own three vertices, as OBJ texture seams do
    split_f = np.arange(len(split_v)).reshape(-1, 3)
    split_f = np.vstack([split_f, [[0, 0, 1]]])
    welded_v, welded_f = weld(split_v, split_f)
    assert len(welded_v) == 8
    assert len(welded_f) == 12


def test_point_triangle_distance_matches_dense_sampling():
    rng = np.random.default_rng(3)
    triangles = rng.normal(size=(40, 3, 3))
    points = rng.normal(size=(40, 3)) * 2
    exact = point_triangle_distance(points, triangles)
    u, v = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    inside = (u + v) <= 1
    u, v = u[inside], v[inside]
    for point, tri, d in zip(points, triangles, exact):
        dense = tri[0] + u[:, None] * (tri[1] - tri[0]) + v[:, None] * (tri[2] - tri[0])
        sampled = np.linalg.norm(dense - point, axis=1).min()
        assert d <= sampled + 1e-12 and sampled - d < 0.02
    unit = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]] * 3, float)
    probes = np.array([[0.25, 0.25, 0.7], [2.0, 0.0, 0.0], [1.0, 1.0, 0.0]])  # over the face, past a corner, an edge
    np.testing.assert_allclose(point_triangle_distance(probes, unit), [0.7, 1.0, np.sqrt(0.5)])


def test_concavity_is_zero_for_convex_and_large_for_l_and_hollow_shapes():
    box = box_mesh()
    assert concavity(*box) < 1e-9
    assert concavity(*l_mesh()) > 0.15
    # An open-fronted hollow box (five thick walls) is what a cabinet shell looks like.
    walls = [box_mesh((0.02, 0.4, 0.4), (0.19, 0, 0)), box_mesh((0.4, 0.02, 0.4), (0, 0.19, 0)),
             box_mesh((0.4, 0.02, 0.4), (0, -0.19, 0)), box_mesh((0.4, 0.4, 0.02), (0, 0, 0.19)),
             box_mesh((0.4, 0.4, 0.02), (0, 0, -0.19))]
    v = np.concatenate([w[0] for w in walls])
    f = np.concatenate([w[1] + 8 * i for i, w in enumerate(walls)])
    assert concavity(v, f) > 0.2


def test_convex_piece_passes_as_one_outward_hull(tmp_path, no_coacd):
    result = piece_hulls(*box_mesh(), label="box", cache_dir=tmp_path)
    assert len(result.hulls) == 1 and result.notes == ()
    hull = result.hulls[0]
    assert len(hull.vertices) == 8
    assert signed_volume(hull) == pytest.approx(0.3 * 0.2 * 0.1, rel=1e-9)
    assert result.stats == hull_cache.HullStats()


def test_flat_quad_is_thickened_into_a_slab(tmp_path, no_coacd):
    quad_v = np.array([[0, 0, 0], [0.4, 0, 0], [0.4, 0.3, 0], [0, 0.3, 0]], float)
    quad_f = np.array([[0, 1, 2], [0, 2, 3]])
    result = piece_hulls(quad_v, quad_f, label="glass", cache_dir=tmp_path)
    assert len(result.hulls) == 1
    assert "flat" in result.notes[0] and "glass" in result.notes[0]
    thickness = np.ptp(result.hulls[0].vertices[:, 2])
    assert thickness == pytest.approx(0.01 * 0.4)
    assert signed_volume(result.hulls[0]) == pytest.approx(0.4 * 0.3 * thickness)
    # A small flat piece gets the minimum thickness instead (1 mm in the object's units).
    tiny = piece_hulls(quad_v * 0.05, quad_f, label="button", cache_dir=tmp_path)
    assert np.ptp(tiny.hulls[0].vertices[:, 2]) == pytest.approx(HullParams().min_thickness)


def test_tiny_and_degenerate_pieces_are_dropped_with_notes(tmp_path):
    triangle = piece_hulls(np.eye(3), np.array([[0, 1, 2]]), label="tri", cache_dir=tmp_path)
    assert triangle.hulls == () and "3 distinct vertices" in triangle.notes[0]
    line_v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float)
    line = piece_hulls(line_v, np.array([[0, 1, 2], [1, 2, 3]]), label="line", cache_dir=tmp_path)
    assert line.hulls == () and "line" in line.notes[0]
    no_faces = piece_hulls(np.random.default_rng(0).random((10, 3)), np.zeros((0, 3), int), label="cloud",
                           cache_dir=tmp_path)
    assert no_faces.hulls == () and "no usable faces" in no_faces.notes[0]


def test_bad_input_raises_value_error_naming_the_piece(tmp_path):
    v, f = box_mesh()
    v[3, 1] = np.nan
    with pytest.raises(ValueError, match="door/panel.*NaN"):
        piece_hulls(v, f, label="door/panel", cache_dir=tmp_path)
    with pytest.raises(ValueError, match="out of range"):
        piece_hulls(box_mesh()[0], box_mesh()[1] + 5, label="x", cache_dir=tmp_path)


def test_big_hulls_are_capped_in_vertices_and_facet_corners(tmp_path, no_coacd):
    rng = np.random.default_rng(1)
    points = rng.normal(size=(400, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    sphere = hull_geometry.convex_hull(points)
    result = piece_hulls(sphere.vertices, sphere.faces, label="ball", cache_dir=tmp_path)
    assert len(result.hulls) == 1 and 32 <= len(result.hulls[0].vertices) <= 64
    # A 64-sided prism: 128 vertices, two 64-corner caps -> <= 64 vertices, <= 20 corners a facet.
    angles = np.arange(64) * 2 * np.pi / 64
    ring = np.c_[np.cos(angles), np.sin(angles)]
    prism = hull_geometry.convex_hull(np.concatenate([np.c_[ring, np.zeros(64)], np.c_[ring, np.ones(64)]]))
    capped = piece_hulls(prism.vertices, prism.faces, label="rod", cache_dir=tmp_path).hulls[0]
    assert len(capped.vertices) <= 64
    assert hull_geometry._excess_facet_vertices(capped, hull_geometry.MAX_FACE_VERTICES).size == 0
    top = capped.vertices[:, 2] > 0.5
    assert 3 <= top.sum() <= 20


def test_disjoint_components_become_separate_hulls(tmp_path, no_coacd):
    a, fa = box_mesh(centre=(0, 0, 0))
    b, fb = box_mesh(centre=(1, 0, 0))
    result = piece_hulls(np.concatenate([a, b]), np.concatenate([fa, fb + 8]), label="two", cache_dir=tmp_path)
    assert len(result.hulls) == 2
    centres = sorted(float(h.vertices[:, 0].mean()) for h in result.hulls)
    assert centres == pytest.approx([0.0, 1.0])


def test_small_details_keep_their_convex_hull(tmp_path, no_coacd):
    v, f = l_mesh()
    result = piece_hulls(v, f, label="knob", params=HullParams(detail_size=1.0), cache_dir=tmp_path)
    assert len(result.hulls) == 1


def test_concave_piece_goes_through_coacd_and_the_cache(tmp_path, monkeypatch):
    v, f = l_mesh()
    first = piece_hulls(v, f, label="L", cache_dir=tmp_path)
    assert first.stats.coacd_runs == 1 and first.stats.cache_hits == 0
    assert len(first.hulls) >= 2 and "CoACD" in first.notes[0]
    assert all(len(h.vertices) <= 64 and signed_volume(h) > 0 for h in first.hulls)
    union = np.concatenate([h.vertices for h in first.hulls])
    assert np.allclose(union.min(axis=0), v.min(axis=0), atol=0.01)
    assert np.allclose(union.max(axis=0), v.max(axis=0), atol=0.01)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    with np.load(files[0], allow_pickle=False) as data:
        assert int(data["count"]) >= 2

    monkeypatch.setattr(coacd, "run_coacd", lambda *a, **k: (_ for _ in ()).throw(AssertionError("cache miss")))
    second = piece_hulls(v, f, label="L", cache_dir=tmp_path)
    assert second.stats.coacd_runs == 0 and second.stats.cache_hits == 1
    assert len(second.hulls) == len(first.hulls)
    for a, b in zip(first.hulls, second.hulls):
        assert np.array_equal(a.vertices, b.vertices)


def test_corrupt_cache_file_is_recomputed(tmp_path):
    v, f = l_mesh()
    welded = weld(v, f)
    path = tmp_path / f"{hull_cache.mesh_hash(*welded, CoacdParams())}.npz"
    path.write_bytes(b"not a zip file")
    result = piece_hulls(v, f, label="L", cache_dir=tmp_path)
    assert result.stats.coacd_runs == 1 and len(result.hulls) >= 2
    with np.load(path, allow_pickle=False) as data:
        assert int(data["count"]) >= 2


def test_cache_key_covers_mesh_and_coacd_params_only():
    v, f = l_mesh()
    key = hull_cache.mesh_hash(v, f, CoacdParams())
    assert key == hull_cache.mesh_hash(v.copy(), f.copy(), HullParams(detail_size=3.0, concavity_tolerance=0.1).coacd)
    assert key != hull_cache.mesh_hash(v, f, CoacdParams(threshold=0.08))
    moved = v.copy()
    moved[0, 0] += 1e-9
    assert key != hull_cache.mesh_hash(moved, f, CoacdParams())


def test_cache_key_is_stable_so_existing_caches_stay_valid():
    """The hash of a fixed mesh under the default and a changed setting, as computed before CoacdParams existed."""
    v, f = np.arange(24, dtype=float).reshape(8, 3), np.array([[0, 1, 2], [2, 3, 4]])
    assert hull_cache.mesh_hash(v, f, CoacdParams()) == \
        "44a4af78dcc5a23e3fccbc2fe107d2dba4368751d3ba8f90b8bbd8f5a097bf83"
    assert hull_cache.mesh_hash(v, f, CoacdParams(threshold=0.08)) == \
        "81aa33249e684e647c1d3bf748d79bddd1e4a750526a5a380b54c0005c3fca07"


def test_default_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("GAMMA_JAX_CACHE", str(tmp_path))
    assert hull_cache.default_cache_dir() == tmp_path / "coacd"
    monkeypatch.delenv("GAMMA_JAX_CACHE")
    assert hull_cache.default_cache_dir().parts[-3:] == (".cache", "gamma_jax", "coacd")
