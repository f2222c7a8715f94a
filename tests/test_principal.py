"""Polycube-like partitions, the global relaxation on the surface and the mean-span interval term."""

from __future__ import annotations

import igl
import numpy as np
import pytest

from cqcell.mesh.intervals import Layout, assign_intervals, quad_constraints
from cqcell.mesh.partition import is_disk
from cqcell.mesh.principal import DIRECTIONS, principal_partition
from cqcell.mesh.quality import quad_skew_aspect, side_lengths
from cqcell.shapes import hemisphere
from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import SampleKind


@pytest.fixture(scope="module")
def dome():
    s, _ = surface_from_triangles(hemisphere())
    return s


def test_the_cut_hemisphere_is_a_cap_and_four_sides_on_the_same_triangles(dome):
    cut, parts = principal_partition(dome, 0.11)
    cs = cut.surface
    assert cut.changed and cs.area == pytest.approx(dome.area, rel=1e-12)
    assert parts.count == 5 and all(is_disk(cs.faces[parts.labels == p]) for p in range(parts.count))
    # One partition per direction: +X, +Y, -X, -Y around a +Z cap, of equal areas (by symmetry).
    labels = {int(np.unique(cut.labels[parts.labels == p])[0]) for p in range(parts.count)}
    assert labels == {0, 1, 2, 3, 4}
    areas = np.bincount(cut.labels, weights=cs.areas)
    assert areas[[0, 1, 3, 4]] == pytest.approx(np.full(4, areas[0]), rel=1e-3)
    # Each face's normal is nearest its own direction, up to the corner normals' interpolation
    # across one input triangle (about 6 degrees here).
    dots = cs.normals @ DIRECTIONS.T
    agree = np.argmax(dots, axis=1) == cut.labels
    assert (cs.areas * agree).sum() / cs.area > 0.97
    assert np.max(dots.max(axis=1) - dots[np.arange(len(dots)), cut.labels]) < 0.1
    # Every cut vertex lies on the input vertex, edge or face it records.
    v = cs.vertices
    k, r = cut.kind, cut.ref
    at_vertex = k == SampleKind.VERTEX
    assert np.allclose(v[at_vertex], dome.vertices[r[at_vertex]], atol=1e-12)
    on_edge = k == SampleKind.EDGE
    a, b = dome.vertices[dome.edges[r[on_edge], 0]], dome.vertices[dome.edges[r[on_edge], 1]]
    t = np.einsum("ij,ij->i", v[on_edge] - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
    assert np.all((t > 0) & (t < 1)) and np.allclose(a + t[:, None] * (b - a), v[on_edge], atol=1e-12)
    on_face = k == SampleKind.FACE
    d2, face, _ = igl.point_mesh_squared_distance(v[on_face], dome.vertices, dome.faces)
    assert np.sqrt(d2).max() < 1e-12
    # Lifting a cut face's point names an input face that holds it.
    kk, rr = cut.lift(np.full(len(cs.faces), int(SampleKind.FACE)), np.arange(len(cs.faces)))
    centres = v[cs.faces].mean(axis=1)
    tri = dome.vertices[dome.faces[rr]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(kk == SampleKind.FACE)
    assert np.abs(np.einsum("ij,ij->i", centres - tri[:, 0], n / np.linalg.norm(n, axis=1)[:, None])).max() < 1e-12


def test_the_thesis_hemisphere_meshes_in_pure_quads_of_side_l(dome, thesis):
    from cqcell.mesh.build import build_surface_mesh

    inp = next(e for e in thesis["examples"] if e["name"] == "hemisphere")["inputs"]
    L = inp["element_side"]
    m = build_surface_mesh(dome, None, L, inp["angle_criterion_rad"])
    assert len(m.tris) == 0 and not any(m.conformity().values())
    skew, ar = quad_skew_aspect(m.points[m.quads])
    side = side_lengths(m.points, m.quads).mean() / L
    assert skew.mean() <= 1.5 and ar.mean() <= 1.11 and abs(side - 1) <= 0.02
    # The relaxed nodes stay on the dome, and the boundary nodes on its rim.
    d2, _, _ = igl.point_mesh_squared_distance(m.points, dome.vertices, dome.faces)
    assert np.sqrt(d2).max() < 1e-9
    assert np.abs(m.points[m.on_surface_edge, 2]).max() < 1e-9
    assert m.partitions.count == 5 and len(m.partitions.labels) == len(dome.faces)


def test_the_relaxation_squares_up_the_patches_without_moving_them_off_the_surface(dome):
    from cqcell.config import Flattening
    from cqcell.mesh import build

    raw = build._principal_meshes(dome, 0.11, Flattening.LSCM, True)[0]
    relaxed = build._relaxed(dome, raw, 0.11)
    assert np.array_equal(raw.quads, relaxed.quads)
    s0, a0 = quad_skew_aspect(raw.points[raw.quads])
    s1, a1 = quad_skew_aspect(relaxed.points[relaxed.quads])
    assert s1.mean() < 0.5 * s0.mean() and a1.mean() < a0.mean()
    moved = np.linalg.norm(relaxed.points - raw.points, axis=1)
    assert moved.max() < 0.11  # nodes move within a cell: the layout does not turn about the axis
    # The patch corners on the rim stay where they were.
    qp = np.zeros((len(raw.points), 5), dtype=bool)
    for k in range(4):
        qp[raw.quads[:, k], raw.quad_partition] = True
    corners = raw.on_surface_edge & (qp.sum(axis=1) >= 2)
    assert corners.sum() == 4 and np.array_equal(relaxed.points[corners], raw.points[corners])


def test_a_bulging_patch_takes_the_count_of_its_mean_span():
    # Opposite sides of 3.4 alone round to 3; a mean span of 4.4 across the patch gives 4.
    lengths = np.array([3.4, 3.4, 1.0, 1.0])
    equal = quad_constraints([[0], [2], [1], [3]])
    assert assign_intervals(Layout(lengths, equal), 1.0)[:2].tolist() == [3, 3]
    assert assign_intervals(Layout(lengths, equal, spans=[8.8, None]), 1.0)[:2].tolist() == [4, 4]
