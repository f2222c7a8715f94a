"""Metrics on shapes with known answers (thesis eqs 4-1..4-6)."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.mesh.quality import conformity, quad_skew_aspect


def _quad(*pts):
    return np.array([pts], dtype=float)


def test_square_rectangle_rhombus():
    sq = _quad((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0))
    skew, ar = quad_skew_aspect(sq)
    assert skew[0] == pytest.approx(0.0, abs=1e-12) and ar[0] == pytest.approx(1.0)
    rect = _quad((0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0))
    skew, ar = quad_skew_aspect(rect)
    assert skew[0] == pytest.approx(0.0, abs=1e-12) and ar[0] == pytest.approx(2.0)
    c, s = np.cos(np.radians(60)), np.sin(np.radians(60))
    rh = _quad((0, 0, 0), (1, 0, 0), (1 + c, s, 0), (c, s, 0))
    skew, ar = quad_skew_aspect(rh)
    assert skew[0] == pytest.approx(30.0)
    # Equal sides: h1 = h2, so AR = 1 / sin(60).
    assert ar[0] == pytest.approx(1 / s)


def test_conformity_counts():
    quads = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])
    on_edge = np.ones(6, bool)
    assert conformity(quads, np.zeros((0, 3), int), on_edge) == {
        "open_interior_edges": 0,
        "overused_edges": 0,
        "duplicate_elements": 0,
        "repeated_vertex_elements": 0,
        "inconsistent_edges": 0,
    }
    flipped = np.array([[0, 1, 4, 3], [1, 4, 5, 2]])
    assert conformity(flipped, np.zeros((0, 3), int), on_edge)["inconsistent_edges"] == 1
    crack = np.ones(6, bool)
    crack[[1, 4]] = False  # nodes 1 and 4 are not on the surface edge: sides touching them must be shared
    assert conformity(quads[:1], np.zeros((0, 3), int), crack)["open_interior_edges"] == 3


def test_flat_triangle_is_fixed_by_breaking_its_neighbour():
    from cqcell.mesh.quality import corner_angles
    from cqcell.mesh.repair import flip_flat_triangles

    # Triangle 0 has a 160 degree corner at node 2; its neighbour across edge 0-1 is triangle 1.
    pts = np.array([[0, 0, 0], [2, 0, 0], [1, 0.18, 0], [1, -1.5, 0]], float)
    tris = np.array([[2, 0, 1], [0, 3, 1]])
    assert corner_angles(pts[tris]).max() > 135
    out, n = flip_flat_triangles(pts, tris, np.tile([0.0, 0.0, 1.0], (2, 1)))
    assert n == 1
    assert corner_angles(pts[out]).max() < 135
    assert conformity(np.zeros((0, 4), int), out, np.ones(4, bool))["inconsistent_edges"] == 0
