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


def test_interval_assignment_spreads_a_fixed_sum_evenly():
    # A hole of two half circles, 1.57 L each, whose box needs 8 nodes round it: every split with both halves
    # at or above their targets is as close in the first term, and only the even one spreads the excess.
    counts = assign_intervals(Layout(np.array([1.57, 1.57]), fixed=[([0, 1], 8)]), 1.0)
    assert counts.tolist() == [4, 4]
    # Three curves of unequal length share 9 segments about in proportion (2.25, 2.25, 4.5), not 3 each.
    counts = assign_intervals(Layout(np.array([1.0, 1.0, 2.0]), fixed=[([0, 1, 2], 9)]), 1.0)
    assert counts.tolist() == [2, 2, 5]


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


def test_optimiser_squares_up_a_distorted_grid_and_keeps_fixed_nodes():
    from cqcell.mesh.optimise import optimise_quads

    x, y = np.meshgrid(np.arange(4.0), np.arange(4.0), indexing="ij")
    uv = np.c_[x.ravel(), y.ravel()]
    free = np.zeros(16, dtype=bool)
    free[[5, 6, 9, 10]] = True
    moved = uv.copy()
    moved[free] += np.array([[0.3, -0.2], [-0.25, 0.3], [0.2, 0.25], [-0.3, -0.1]])
    quads = grid_quads(3, 3)
    out = optimise_quads(moved, quads, free, 1.0)
    assert np.allclose(out[~free], uv[~free])
    assert np.allclose(out[free], uv[free], atol=1e-3)  # the square grid is the optimum


def _bolt_plate_step(tmp_path):
    """The pure-quad issue's 80 x 60 x 6 mm plate with six 6.5 mm holes, four of them 8 mm from two edges, as STEP."""
    import cadquery as cq

    plate = cq.Workplane().box(80, 60, 6).faces(">Z").workplane().rect(64, 44, forConstruction=True).vertices().hole(6.5)
    plate = plate.faces(">Z").workplane().pushPoints([(-15, 0), (15, 0)]).hole(6.5)
    step = tmp_path / "plate.step"
    cq.exporters.export(plate, str(step))
    return step


def test_a_cad_plate_with_bolt_holes_keeps_its_faces_whole_and_meshes_in_quads(tmp_path):
    """The top and bottom of a plate with six holes are one partition each; patches give them rings of quads."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh
    from cqcell.mesh.partition import is_planar_with_holes, partition

    step = _bolt_plate_step(tmp_path)
    cfg = Config(cell_size=5.0, offset=2.5)
    s = prepare(step, cfg).surface
    parts = partition(s, cfg.angle_criterion)
    flat_z = np.abs(s.normals[:, 2]) > 0.999
    caps = np.unique(parts.labels[flat_z])
    assert len(caps) == 2 and all(is_planar_with_holes(s, parts.faces_of(p)) for p in caps)
    grid = build_surface_mesh(s, None, 5.0, cfg.angle_criterion, mesher=Mesher.GRID)
    m = build_surface_mesh(s, None, 5.0, cfg.angle_criterion, mesher=Mesher.PATCHES)
    for mesh in (grid, m):
        assert not any(mesh.conformity().values())
    caps = np.unique(m.partitions.labels[flat_z])  # merging small partitions renumbers them
    assert len(caps) == 2
    on_caps = [np.isin(m.quad_partition, caps).sum(), np.isin(m.tri_partition, caps).sum()]
    assert on_caps[0] / sum(on_caps) >= 0.9  # the target where L is near the hole diameter
    assert len(m.quads) / m.n_elements >= 0.9


def test_bolt_holes_near_the_corners_get_boxes_on_the_outline_and_even_rings(tmp_path):
    """At L = 6.5, the hole diameter, the corner holes lie 8 mm from two edges: their boxes stand on the outline."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh

    step = _bolt_plate_step(tmp_path)
    cfg = Config(cell_size=6.5, offset=3.25)
    s = prepare(step, cfg).surface
    m = build_surface_mesh(s, None, 6.5, cfg.angle_criterion, mesher=Mesher.PATCHES)
    assert not any(m.conformity().values())
    caps = np.unique(m.partitions.labels[np.abs(s.normals[:, 2]) > 0.999])
    on_caps = np.isin(m.quad_partition, caps).sum(), np.isin(m.tri_partition, caps).sum()
    assert on_caps[0] / sum(on_caps) >= 0.95  # the grid mesher's caps: 194 quads and 32 triangles
    # Each hole's rim on the top: 8 segments, which its two arcs (about 200 and 160 degrees) share 4 and 4, not 6 and 2.
    centres = np.array([(x, y) for x in (-32, 32) for y in (-22, 22)] + [(-15, 0), (15, 0)], float)
    P = m.points
    edges = np.unique(
        np.sort(np.vstack([np.stack([e, np.roll(e, -1, axis=1)], axis=2).reshape(-1, 2) for e in (m.quads, m.tris)]), axis=1), axis=0
    )
    for c in centres:
        on = (np.abs(np.hypot(P[:, 0] - c[0], P[:, 1] - c[1]) - 3.25) < 0.05) & (np.abs(P[:, 2] - 3.0) < 1e-6)
        rim = edges[on[edges].all(axis=1)]
        lengths = np.linalg.norm(P[rim[:, 0]] - P[rim[:, 1]], axis=1)
        assert len(rim) == 8 and lengths.max() / lengths.min() < 1.3


@pytest.mark.parametrize("cell", [4.0, 5.0])
def test_an_l_shaped_face_meshes_as_two_structured_quads(tmp_path, cell):
    """The L-shaped faces of an angle section: one reflex corner, five convex; cut at the reflex corner into two patches, no triangle."""
    import cadquery as cq

    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh
    from cqcell.mesh.quality import quad_skew_aspect

    section = cq.Workplane().polyline([(0, 0), (42, 0), (42, 14), (14, 14), (14, 33), (0, 33)]).close().extrude(9)
    step = tmp_path / "angle.step"
    cq.exporters.export(section, str(step))
    cfg = Config(cell_size=cell, offset=cell / 2)
    s = prepare(step, cfg).surface
    m = build_surface_mesh(s, None, cell, cfg.angle_criterion, mesher=Mesher.AUTO)
    assert not any(m.conformity().values())
    lshape = np.abs(s.normals[:, 2]) > 0.999
    ends = np.unique(m.partitions.labels[lshape])
    assert len(ends) == 2
    assert not np.isin(m.tri_partition, ends).any()
    skew, _ = quad_skew_aspect(m.points[m.quads[np.isin(m.quad_partition, ends)]])
    assert skew.mean() < 1.5
    area = sum(float(s.areas[m.partitions.labels == p].sum()) for p in ends)
    assert area == pytest.approx(2 * (42 * 14 + 14 * 19), rel=1e-9)


def test_the_round_end_faces_of_a_rod_mesh_as_o_grids(tmp_path):
    """A cylinder's flat ends have no corners: each becomes a square and four ring patches, its outline's count a multiple of 4."""
    import cadquery as cq

    from cqcell.config import Config, Flattening
    from cqcell.inputs import prepare
    from cqcell.mesh.boundary import boundary_nodes
    from cqcell.mesh.build import _patch_meshes
    from cqcell.mesh.partition import merge_small, partition

    step = tmp_path / "rod.step"
    cq.exporters.export(cq.Workplane().circle(20).extrude(12), str(step))
    cfg = Config(cell_size=4.0, offset=2.0)
    s = prepare(step, cfg).surface
    parts = merge_small(s, partition(s, cfg.angle_criterion), min_area=16.0)
    nodes = boundary_nodes(s, parts.labels, 4.0)
    # The patch meshes without and with the discs (as --mesher patches builds them); the mesh score then weighs them.
    plain, with_discs, *_ = _patch_meshes(s, None, parts, nodes, 4.0, Flattening.LSCM, False, True, True)
    ends = np.unique(parts.labels[np.abs(s.normals[:, 2]) > 0.999])
    assert len(ends) == 2
    assert np.isin(plain.tri_partition, ends).any()
    m = with_discs
    assert not any(m.conformity().values())
    assert not np.isin(m.tri_partition, ends).any()
    for p in ends:
        q = m.quads[m.quad_partition == p]
        # An O-grid of q x q and 4 q x m quads: its outline has 4 q nodes, none of them a corner of three quads.
        edges = np.sort(np.stack([q, np.roll(q, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
        keys, uses = np.unique(edges, axis=0, return_counts=True)
        rim = keys[uses == 1]
        assert len(rim) % 4 == 0 and len(q) >= (len(rim) // 4) ** 2
        centre = m.points[np.unique(q)].mean(axis=0)
        assert np.hypot(centre[0], centre[1]) < 1.0


def test_a_filleted_plate_with_holes_keeps_its_top_whole_with_the_fillet_halves(tmp_path):
    """A block whose top edges and hole rims are filleted: the top and the fillets' halves turned from it are one plate.

    Cut into four disks, that top meshed in 66 % triangles at L = 5 and 138 of its cells were left out thinned; a
    plate of 80 x 60 x 6 mm with filleted edges and four holes stopped with an error ("struts of neighbouring cells
    meet ... use a smaller --cell-size").
    """
    import cadquery as cq

    from cqcell.config import Config
    from cqcell.pipeline import Stage, run

    block = cq.Workplane().box(40, 30, 10).edges("|Z").fillet(4).faces(">Z").workplane().pushPoints([(-12, 0), (12, 0)]).hole(6)
    block = block.faces(">Z").edges().fillet(1)
    step = tmp_path / "block.step"
    cq.exporters.export(block, str(step))
    res = run(step, Config(cell_size=5.0, offset=2.5, stl_only=True), None, until=Stage.GRAPH, figures=False)
    m = res.mesh
    assert not any(m.conformity().values())
    assert len(m.tris) <= 0.05 * m.n_elements
    assert res.report["offset"]["thinning"]["elements_left_out"] == 0
    assert res.report["lattice"]["elements_left_out_crowded"] == 0


def test_patch_mesh_conforms_across_every_shared_curve(thesis):
    """The thesis half cylinder: three four-sided partitions, no triangle, better than the grid mesher."""
    from cqcell.config import Mesher
    from cqcell.mesh.build import build_surface_mesh
    from cqcell.shapes import half_cylinder
    from cqcell.surface.load import surface_from_triangles

    inp = next(e for e in thesis["examples"] if e["name"] == "half_cylinder")["inputs"]
    s, _ = surface_from_triangles(half_cylinder())
    meshes = [build_surface_mesh(s, None, inp["element_side"], inp["angle_criterion_rad"], mesher=k) for k in (Mesher.PATCHES, Mesher.GRID)]
    m, grid = meshes
    assert not any(m.conformity().values())
    assert len(m.tris) == 0 and m.partitions.count == 3
    skew, ar = quad_skew_aspect(m.points[m.quads])
    skew_g, ar_g = quad_skew_aspect(grid.points[grid.quads])
    assert skew.mean() < skew_g.mean() and ar.mean() < ar_g.mean() and ar.mean() < 1.05


def _flat_polygon(n: int, radius: float, rings: int = 12) -> np.ndarray:
    """(t, 3, 3) float: a regular n-gon in the plane z = 0, as a fan of finely split triangles."""
    ang = 2 * np.pi * np.arange(n) / n
    corners = radius * np.c_[np.cos(ang), np.sin(ang), np.zeros(n)]
    tris = []
    for k in range(n):
        a, b = corners[k], corners[(k + 1) % n]
        # The fan triangle (centre, a, b) split into rings^2 triangles.
        P = lambda i, j: (i * a + j * b) / rings  # noqa: E731
        for i in range(rings):
            for j in range(rings - i):
                tris.append([P(i, j), P(i + 1, j), P(i, j + 1)])
                if i + j < rings - 1:
                    tris.append([P(i + 1, j), P(i + 1, j + 1), P(i, j + 1)])
    return np.array(tris)


def test_ngon_counts_split_each_side_at_its_spokes():
    from cqcell.mesh.ngon_patches import spoke_counts

    assert spoke_counts(np.array([5, 7, 6])).tolist() == [4, 2, 3]  # side k = s(k-1) + s(k+1)
    assert spoke_counts(np.array([5, 7, 7])) is None  # an odd total has no split
    s = spoke_counts(np.array([4, 5, 6, 5, 6, 4]))  # six sides: two triples of alternate spokes
    assert s is not None and all(s[(k - 1) % 6] + s[(k + 1) % 6] == c for k, c in enumerate([4, 5, 6, 5, 6, 4]))


@pytest.mark.parametrize("n", [3, 5])
def test_a_flat_triangle_and_pentagon_mesh_in_conforming_quads_only(n):
    """One partition with n corners, split into n structured quads on the surface's interval assignment."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh

    tris = _flat_polygon(n, 3.0)
    cfg = Config(cell_size=0.5, offset=0.25)
    s = prepare(tris, cfg).surface
    m = build_surface_mesh(s, None, 0.5, cfg.angle_criterion, mesher=Mesher.PATCHES)
    assert len(m.tris) == 0 and len(m.quads) > 0
    assert not any(m.conformity().values()), m.conformity()
    p = m.points[m.quads]
    area = 0.5 * np.abs(np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])[:, 2]).sum()
    assert area == pytest.approx(0.5 * n * 9.0 * np.sin(2 * np.pi / n), rel=1e-6)
    skew, _ = quad_skew_aspect(p)
    assert skew.mean() < (15.0 if n == 3 else 10.0)
