"""Offsets by both methods, the fold check, and layered cells (thesis §3.7-3.8)."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.cells import build_cells
from cqcell.config import OffsetMethod
from cqcell.errors import OffsetError
from cqcell.geometry import corner_jacobians
from cqcell.mesh.build import build_surface_mesh
from cqcell.offset.layers import flipped, offset_layers
from cqcell.shapes import EXAMPLES, plane_concave
from cqcell.surface.distance import closest_points, depth_inside
from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import sample

CONVEX_ONLY = {"half_cylinder", "hemisphere", "conic"}


def _setup(ex):
    s, _ = surface_from_triangles(EXAMPLES[ex["name"]]())
    inp = ex["inputs"]
    smp = sample(s, inp["sample_length"])
    m = build_surface_mesh(s, smp, inp["element_side"], inp["angle_criterion_rad"])
    return s, smp, m, inp["offset"]


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_fast_offset_targets(thesis, name):
    ex = next(e for e in thesis["examples"] if e["name"] == name)
    s, smp, m, D = _setup(ex)
    off = offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], D)
    p = off.layers[0]
    true, _, _ = closest_points(s, p)
    assert true.min() >= 0.999 * D
    corner = np.linalg.norm(p - m.points, axis=1)
    # Nodes on a sharp concave crease cannot be nearer than D / cos(half the bend) to their
    # offset: on example 1 (120 degrees) that alone puts the mean 0.6 % above D, so there the
    # bar is the thesis's own mean; everywhere else 0.5 %.
    bound = 0.005 if name != "two_planes" else ex["offset_fast"]["mean"] / D - 1
    assert abs(corner.mean() / D - 1) <= bound
    if name in CONVEX_ONLY:
        assert corner.max() <= 1.005 * D
    assert not any(flipped(m.points, p, el).any() for el in (m.quads, m.tris))
    cells = build_cells(m.points, off.layers, m.quads, m.tris, m.quad_partition, m.tri_partition)
    for conn in (cells.hexes, cells.wedges):
        if len(conn):
            assert corner_jacobians(cells.points, conn).min() > 0


@pytest.mark.parametrize("name", ["two_planes", "hemisphere", "plane_convex"])
def test_pointcloud_offset(thesis, name):
    ex = next(e for e in thesis["examples"] if e["name"] == name)
    s, smp, m, D = _setup(ex)
    off = offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], D, method=OffsetMethod.POINTCLOUD)
    true, _, _ = closest_points(s, off.layers[0])
    assert true.min() >= 0.999 * D
    assert off.seconds < 60


def test_layers_share_nodes_and_stack(thesis):
    ex = next(e for e in thesis["examples"] if e["name"] == "half_cylinder")
    s, smp, m, D = _setup(ex)
    off = offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], D, layers=3)
    cells = build_cells(m.points, off.layers, m.quads, m.tris, m.quad_partition, m.tri_partition)
    n = len(m.points)
    assert cells.count == 3 * (len(m.quads) + len(m.tris))
    # The top of layer k is the bottom of layer k + 1: same node ids.
    h = cells.hexes.reshape(3, -1, 8)
    np.testing.assert_array_equal(h[0, :, 4:], h[1, :, :4])
    for k in range(3):
        true, _, _ = closest_points(s, cells.points[(k + 1) * n : (k + 2) * n])
        assert true.min() >= 0.999 * (k + 1) * D
    assert corner_jacobians(cells.points, cells.hexes).min() > 0


def test_offset_beyond_concave_radius_is_refused_when_strict():
    s, _ = surface_from_triangles(plane_concave())  # concave quarter cylinder of radius 5
    smp = sample(s, 0.125)
    m = build_surface_mesh(s, smp, 0.32, 0.5)
    with pytest.raises(OffsetError, match=r"use --offset [0-9.]+ or less, or leave out --strict-offset"):
        offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], 6.0, strict=True)


@pytest.mark.parametrize("flip", [False, True])
def test_depth_inside_a_box_is_signed(flip):
    """Depth in a closed 4 x 2 x 2 box: the distance to its nearest face, negative outside, whichever way it is wound."""
    import trimesh

    from cqcell.surface.topology import Surface

    box = trimesh.creation.box((4.0, 2.0, 2.0))
    faces = np.asarray(box.faces)
    s = Surface(np.asarray(box.vertices), faces[:, ::-1] if flip else faces)
    pts = np.array([[0, 0, 0], [1.5, 0, 0.2], [2.5, 0, 0], [0, 0, 1.5], [3, 2, 2]], float)
    expected = [1.0, 0.5, -0.5, -0.5, -np.sqrt(3)]
    assert depth_inside(s, pts) == pytest.approx(expected)
