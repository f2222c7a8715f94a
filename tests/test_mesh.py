"""The surface mesh on the eight thesis examples and on real models (thesis §3.3-3.6, Table 5-1)."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.config import Flattening
from cqcell.mesh.build import build_surface_mesh
from cqcell.mesh.flatten import flatten, signed_areas
from cqcell.mesh.partition import is_disk, partition
from cqcell.mesh.quality import mesh_area, quad_skew_aspect, side_lengths, triangulate_elements
from cqcell.shapes import EXAMPLES, conic, half_cylinder, hemisphere
from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import sample

from .conftest import model_triangles

NAMES = list(EXAMPLES)


def _mesh(example):
    s, _ = surface_from_triangles(EXAMPLES[example["name"]]())
    inp = example["inputs"]
    smp = sample(s, inp["sample_length"])
    return s, smp, build_surface_mesh(s, smp, inp["element_side"], inp["angle_criterion_rad"])


@pytest.mark.parametrize("name", NAMES)
def test_thesis_example_targets(thesis, name):
    ex = next(e for e in thesis["examples"] if e["name"] == name)
    s, smp, m = _mesh(ex)
    L = ex["inputs"]["element_side"]
    c = m.conformity()
    assert c == {k: 0 for k in c}, c
    # Coverage: area and distance of every sample from the mesh.
    assert mesh_area(m.points, m.quads, m.tris) >= 0.95 * s.area
    import igl

    d2, _, _ = igl.point_mesh_squared_distance(smp.points, m.points, triangulate_elements(m.quads, m.tris))
    assert np.sqrt(d2.max()) <= 0.5 * L
    # Square-ness no worse than the thesis (Table 5-1), mean side within 3 % of L.
    skew, ar = quad_skew_aspect(m.points[m.quads])
    th = ex["mesh"]
    pct = len(m.tris) / (len(m.tris) + len(m.quads))
    assert pct <= th["tris"] / (th["tris"] + th["quads"]) + 1e-12
    assert skew.mean() <= th["skew"]["mean"]
    assert ar.mean() <= th["aspect_ratio"]["mean"]
    assert abs(side_lengths(m.points, m.quads).mean() / L - 1) <= 0.03


def test_elements_wound_to_the_stl_normal():
    s, _ = surface_from_triangles(hemisphere())
    m = build_surface_mesh(s, None, 0.11, 1.2)
    for el in (m.quads, m.tris):
        p = m.points[el]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        assert np.all(np.einsum("ij,ij->i", n, p.mean(axis=1)) > 0)  # outward, like the STL


def test_closed_surfaces_partition_into_disks():
    for make, crit in ((conic, 1.3), (hemisphere, 1.2)):
        s, _ = surface_from_triangles(make())
        parts = partition(s, crit)
        assert parts.count >= 2
        for p in range(parts.count):
            assert is_disk(s.faces[parts.faces_of(p)])


@pytest.mark.parametrize("method", list(Flattening))
def test_flattening_keeps_lengths_on_a_developable_patch(method):
    s, _ = surface_from_triangles(half_cylinder())
    sel = np.flatnonzero(s.normals[:, 2] > 0.5)  # a 120 degree strip, developable
    faces = s.faces[sel]
    verts, local = np.unique(faces, return_inverse=True)
    V, F = s.vertices[verts], local.reshape(-1, 3)
    uv = flatten(V, F, method)
    assert np.all(signed_areas(uv, F) > 0)
    e3 = np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1)
    e2 = np.linalg.norm(uv[F[:, 1]] - uv[F[:, 0]], axis=1)
    assert np.max(np.abs(e2 / e3 - 1)) < 0.02


@pytest.mark.parametrize("name", ["fandisk", "torus", "capsule"])
def test_real_models_conform(name):
    s, _ = surface_from_triangles(model_triangles(name))
    L = float(np.ptp(s.vertices, axis=0).max()) / 20
    m = build_surface_mesh(s, None, L, 0.8)
    c = m.conformity()
    assert c == {k: 0 for k in c}, c
    assert mesh_area(m.points, m.quads, m.tris) >= 0.95 * s.area


@pytest.mark.parametrize("name", ["half_cylinder", "hemisphere"])
def test_mesh_does_not_depend_on_the_model_units(name):
    """The same surface in other units (exactly or with rounding noise) gives the same mesh, scaled.

    The global relaxation converges to a tolerance, so the mean skew agrees
    to 1e-4 of itself, not to the last bit.
    """
    results, skews = [], []
    for scale in (1.0, 1.0 + 1e-7, 25.4):
        s, _ = surface_from_triangles(EXAMPLES[name]() * scale)
        L = 0.12 * scale
        m = build_surface_mesh(s, sample(s, L / 4), L, 0.9)
        skew, _ = quad_skew_aspect(m.points[m.quads])
        results.append((m.partitions.count, len(m.quads), len(m.tris)))
        skews.append(float(skew.mean()))
    assert results[0] == results[1] == results[2], results
    assert skews[1] == pytest.approx(skews[0], rel=1e-4) and skews[2] == pytest.approx(skews[0], rel=1e-4), skews


def test_a_rectangle_that_is_no_multiple_of_the_cell_is_meshed_without_skew():
    """Known answer: 1.03 x 0.67 at L = 0.1 has 10 x 7 pieces on its sides, so 70 rectangles of 0.103 x 0.0957."""
    from .conftest import grid_tris

    s, _ = surface_from_triangles(grid_tris(5, 4) * np.array([1.03 / 5, 0.67 / 4, 1.0]))
    m = build_surface_mesh(s, None, 0.1, 0.5)
    assert (len(m.quads), len(m.tris)) == (70, 0)
    skew, ar = quad_skew_aspect(m.points[m.quads])
    assert skew.max() < 1e-6
    assert ar.max() == pytest.approx(0.103 / (0.67 / 7), rel=1e-6)
    assert mesh_area(m.points, m.quads, m.tris) == pytest.approx(1.03 * 0.67, rel=1e-9)


def test_a_staircase_boundary_has_no_corners_but_its_ends():
    """Partition boundaries follow STL edges; measured over the cell size, a staircase of unit steps is one line."""
    from cqcell.mesh.boundary import find_corners, partition_edges

    from .conftest import grid_tris

    s, _ = surface_from_triangles(grid_tris(8, 8))
    cell = np.floor(s.vertices[s.faces].mean(axis=1)[:, :2]).astype(int)
    labels = (cell.sum(axis=1) >= 8).astype(np.int64)  # a diagonal staircase between two partitions
    on = partition_edges(s, labels)
    for window in (0.0, 2.0):
        c = find_corners(s, labels, on, np.radians(35.0), window)
        pts = {tuple(p) for p in s.vertices[c][:, :2].tolist()}
        staircase = {p for p in pts if 0 < p[0] < 8 and 0 < p[1] < 8}
        assert (len(staircase) > 10) if window == 0 else not staircase, (window, sorted(staircase))
        assert {(1.0, 8.0), (8.0, 1.0)} <= pts  # the two ends, where it meets the surface edge


def test_a_square_whose_boundary_loop_starts_at_a_corner_meshes_as_an_exact_grid():
    """The loop of a square grid's boundary starts at its first vertex, a corner: it must stay one corner, not three."""
    from .conftest import grid_tris

    surface, _ = surface_from_triangles(grid_tris(8, 8, 3.0))  # 24 x 24, input vertices every 3
    mesh = build_surface_mesh(surface, sample(surface, 2.0), 6.0, 0.87)
    assert len(mesh.quads) == 16 and len(mesh.tris) == 0
    skew, aspect = quad_skew_aspect(mesh.points[mesh.quads])
    assert np.max(skew) < 1e-6 and np.max(aspect) < 1 + 1e-9
    assert np.allclose(side_lengths(mesh.points, mesh.quads), 6.0)
