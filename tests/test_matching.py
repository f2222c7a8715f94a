"""The thesis's own grid matching and boundary matching (§3.5-3.6), beside the default shared nodes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cqcell.config import BoundaryMatching
from cqcell.mesh.build import build_surface_mesh
from cqcell.mesh.matching import combine_counts, zip_cracks
from cqcell.mesh.quality import conformity, mesh_area, newell_normals, quad_skew_aspect
from cqcell.shapes import EXAMPLES
from cqcell.surface.distance import closest_points
from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import sample


def test_combining_starts_at_the_beginning_of_the_boundary():
    # The thesis's two examples (§3.6): 7 against 6 and 8 against 6 points.
    assert combine_counts(7, 6) == [2, 1, 1, 1, 1, 1]
    assert combine_counts(8, 6) == [2, 2, 1, 1, 1, 1]
    assert combine_counts(5, 5) == [1] * 5
    assert sum(combine_counts(13, 4)) == 13


def _edge_uses(quads, tris):
    uses: dict[tuple[int, int], int] = {}
    for el in list(quads) + list(tris):
        for k in range(len(el)):
            e = tuple(sorted((el[k], el[(k + 1) % len(el)])))
            uses[e] = uses.get(e, 0) + 1
    return uses


def test_a_crack_between_two_partitions_is_zipped():
    # Left partition: one quad with the edge 1-2. Right: two quads through node 6 on that edge.
    quads = [[0, 1, 2, 3], [1, 4, 7, 6], [6, 7, 5, 2]]
    qpart = [0, 1, 1]
    outline = {(0, 1), (1, 4), (4, 7), (5, 7), (2, 5), (2, 3), (0, 3)}
    before = _edge_uses(quads, [])
    assert before[(1, 2)] == before[(1, 6)] == before[(2, 6)] == 1
    mapping, cracks = zip_cracks(quads, [], qpart, [], lambda a, b: (a, b) in outline)
    assert cracks == 1 and set(mapping) == {6} and mapping[6] in (1, 2)
    # Remapped: one right quad loses a corner and becomes a triangle; edge 1-2 is now shared.
    q = [[mapping.get(x, x) for x in el] for el in quads]
    tris = [[x for k, x in enumerate(el) if x != el[k - 1]] for el in q if len(set(el)) == 3]
    quads2 = [el for el in q if len(set(el)) == 4]
    assert len(quads2) == 2 and len(tris) == 1
    after = _edge_uses(quads2, tris)
    assert after[(1, 2)] == 2
    assert conformity(np.array(quads2), np.array(tris), np.ones(8, bool))["inconsistent_edges"] == 0


def _flat_square(n: int = 7):
    x = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    F = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            F += [[a, a + n + 1, a + n + 2], [a, a + n + 2, a + 1]]
    return V[np.array(F)]


def test_thesis_matching_on_a_unit_square_gives_its_hundred_squares():
    """Known answer: a 1 x 1 square at L = 0.1 is 100 quads, each point a sample, none further from its grid place than the sampling allows."""
    s, _ = surface_from_triangles(_flat_square())
    smp = sample(s, 0.025)
    m = build_surface_mesh(s, smp, 0.1, 0.5, boundary_matching=BoundaryMatching.THESIS)
    assert (len(m.quads), len(m.tris)) == (100, 0)
    assert mesh_area(m.points, m.quads, m.tris) == pytest.approx(1.0, rel=1e-9)
    # Every node is a sample (the thesis's matching), and lies within half a sample spacing (diagonally) of a grid vertex.
    d, _ = cKDTree(smp.points).query(m.points)
    assert d.max() < 1e-12
    off = m.points[:, :2] / 0.1 - np.round(m.points[:, :2] / 0.1)
    assert np.abs(off).max() * 0.1 <= 0.025
    skew, ar = quad_skew_aspect(m.points[m.quads])
    assert skew.max() < 15 and ar.max() < 1.3  # snapping to samples costs squareness


@pytest.mark.parametrize("name", ["two_planes", "half_cylinder", "plane_convex", "conic"])
def test_thesis_matching_conforms_where_it_can(thesis, name):
    ex = next(e for e in thesis["examples"] if e["name"] == name)
    inp = ex["inputs"]
    s, _ = surface_from_triangles(EXAMPLES[name]())
    smp = sample(s, inp["sample_length"])
    m = build_surface_mesh(s, smp, inp["element_side"], inp["angle_criterion_rad"], boundary_matching="thesis")
    c = m.conformity()
    assert c == {k: 0 for k in c}, c
    assert mesh_area(m.points, m.quads, m.tris) >= 0.95 * s.area
    assert m.repairs["lines_equal"] + m.repairs["lines_unequal"] >= m.partitions.count - 1
    # Wound to the STL normal: every element's normal agrees with the face nearest its centre.
    for el in (m.quads, m.tris):
        n = newell_normals(m.points, el)
        _, face, _ = closest_points(s, m.points[el].mean(axis=1))
        assert np.all(np.einsum("ij,ij->i", n, s.normals[face]) > 0)
