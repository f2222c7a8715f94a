"""Building blocks of the patch mesher: interval assignment, Coons fill and the n-gon split."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.errors import MeshError
from cqcell.mesh.coons import coons_grid, grid_quads
from cqcell.mesh.intervals import Layout, assign_intervals, quad_constraints
from cqcell.mesh.ngon import resample, split_ngon
from cqcell.mesh.quality import conformity, quad_skew_aspect


def test_interval_assignment_has_the_known_optimum():
    # Two patches in a row share curve 1; their bottoms and tops (curves 0, 1, 2) must agree: 5 beats 4.
    lengths = np.array([5.2, 5.4, 4.1, 2.0, 2.2, 1.9, 2.1])
    equal = quad_constraints([[0], [3], [1], [4]]) + quad_constraints([[1], [5], [2], [6]])
    counts = assign_intervals(Layout(lengths, equal), 1.0)
    assert counts.tolist() == [5, 5, 5, 2, 2, 2, 2]
    # A side made of two curves against one curve, and an even sum.
    counts = assign_intervals(Layout(np.array([1.4, 1.3, 3.0, 1.2, 1.1]), [([0, 1], [2])], [[3, 4]]), 1.0)
    assert counts.tolist() == [2, 1, 3, 1, 1]  # 0.6 + 0.3 + 0 off, against 1.7 for (1, 1, 2); 1 + 1 is even


def test_interval_assignment_reports_an_impossible_layout():
    # One curve must equal itself plus another curve of at least one segment.
    with pytest.raises(MeshError, match="no segment counts"):
        assign_intervals(Layout(np.array([2.0, 1.0]), [([0], [0, 1])]), 1.0)


def test_coons_fill_of_a_rectangle_is_the_square_grid():
    W, H, n, m = 3.0, 2.0, 6, 4
    x, y = np.linspace(0, W, n + 1), np.linspace(0, H, m + 1)
    bottom = np.c_[x, np.zeros_like(x)]
    top = np.c_[x, np.full_like(x, H)]
    left = np.c_[np.zeros_like(y), y]
    right = np.c_[np.full_like(y, W), y]
    grid = coons_grid(bottom, right, top, left)
    X, Y = np.meshgrid(x, y, indexing="ij")
    assert np.allclose(grid[..., 0], X) and np.allclose(grid[..., 1], Y)
    quads = grid_quads(n, m)
    pts3 = np.c_[grid.reshape(-1, 2), np.zeros((n + 1) * (m + 1))]
    skew, ar = quad_skew_aspect(pts3[quads])
    assert np.allclose(skew, 0.0, atol=1e-9) and np.allclose(ar, 1.0)
    with pytest.raises(ValueError, match="same number"):
        coons_grid(bottom, right, top[:-1], left)


def test_coons_fill_keeps_a_curved_boundary_and_its_spacing():
    # A quarter annulus: boundary nodes are kept exactly, interior nodes lie between the arcs.
    t = np.linspace(0, np.pi / 2, 9)
    inner, outer = np.c_[np.cos(t), np.sin(t)], 2 * np.c_[np.cos(t), np.sin(t)]
    r = np.linspace(1, 2, 5)
    bottom, top = np.c_[r, np.zeros_like(r)], np.c_[np.zeros_like(r), r]
    grid = coons_grid(bottom, outer, top, inner)  # i from inner to outer radius, j along the arc
    assert np.allclose(grid[:, 0], bottom) and np.allclose(grid[-1, :], outer) and np.allclose(grid[0, :], inner)
    rad = np.linalg.norm(grid, axis=-1)
    assert (rad >= 1 - 1e-9).all() and (rad <= 2 + 1e-9).all()


@pytest.mark.parametrize("n", [3, 5, 6])
def test_ngon_split_gives_conforming_counter_clockwise_quads(n):
    ang = 2 * np.pi * np.arange(n) / n
    corners = 3.0 * np.c_[np.cos(ang), np.sin(ang)]
    sides = [resample(np.array([corners[k], corners[(k + 1) % n]]), 20) for k in range(n)]
    points, quads = split_ngon(sides, 0.5)
    p = points[quads]
    area = 0.5 * np.sum(p[:, :, 0] * np.roll(p[:, :, 1], -1, 1) - np.roll(p[:, :, 0], -1, 1) * p[:, :, 1], axis=1)
    assert (area > 0).all()
    polygon = 0.5 * n * 9.0 * np.sin(2 * np.pi / n)
    assert area.sum() == pytest.approx(polygon, rel=1e-9)
    on_edge = np.zeros(len(points), dtype=bool)
    for k in range(n):  # nodes on the polygon's sides
        a, b = corners[k], corners[(k + 1) % n]
        e, w = b - a, points - a
        d = (e[0] * w[:, 1] - e[1] * w[:, 0]) / np.linalg.norm(e)
        on_edge |= np.abs(d) < 1e-9
    bad = conformity(quads, np.zeros((0, 3), dtype=np.int64), on_edge)
    assert not any(bad.values()), bad
    # Every side is divided as the other patches of the surface would see it: the sum of its halves.
    assert len(np.unique(quads)) == len(points)
