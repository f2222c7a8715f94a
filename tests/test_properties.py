"""Property tests on random height fields and ruled surfaces (fixed seed, bounded examples)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cqcell.cells import build_cells
from cqcell.geometry import corner_jacobians, exact_rows, segment_segment_distance
from cqcell.mesh.build import build_surface_mesh
from cqcell.mesh.quality import mesh_area
from cqcell.mesh_out.stl import check_mesh, lattice_mesh
from cqcell.offset.layers import offset_layers
from cqcell.shapes import two_planes
from cqcell.surface.distance import closest_points
from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import sample
from cqcell.truss.diameter import assign_radii
from cqcell.truss.graph import build_graph, check_graph, struts_within
from cqcell.truss.layout import lattice_layout
from cqcell.truss.templates import get_template

from .conftest import grid_tris

SETTINGS = settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


def _check_pipeline(tris, L, D, crit, with_stl=False):
    s, _ = surface_from_triangles(tris)
    smp = sample(s, L / 4)
    m = build_surface_mesh(s, smp, L, crit)
    c = m.conformity()
    assert c == {k: 0 for k in c}, c
    assert mesh_area(m.points, m.quads, m.tris) >= 0.95 * s.area
    off = offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], D)
    true, _, _ = closest_points(s, off.layers[0])
    assert true.min() >= 0.999 * D
    cells = build_cells(m.points, off.layers, m.quads, m.tris, m.quad_partition, m.tri_partition)
    for conn in (cells.hexes, cells.wedges):
        if len(conn):
            assert corner_jacobians(cells.points, conn).min() > 0
    g = build_graph(cells, get_template("bcc"), m.quads, m.tris, 1, L)
    assign_radii(g, None, 0.1 * L, 1)
    assert check_graph(g).components == 1
    if with_stl:
        mesh, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, lattice_layout(g.nodes, g.struts, g.radii_ends, True, 1.3), True, 12)
        assert how["method"] == "stitched", how
        assert check_mesh(mesh).ok


@SETTINGS
@given(
    a=st.floats(0.0, 0.6),
    kx=st.floats(0.2, 1.2),
    ky=st.floats(0.2, 1.2),
    phase=st.floats(0, 3.0),
)
def test_random_height_fields(a, kx, ky, phase):
    tris = grid_tris(12, 10, size=0.5, z=lambda x, y: a * np.sin(kx * x + phase) * np.cos(ky * y))
    _check_pipeline(tris, L=0.45, D=0.2, crit=0.6)


@SETTINGS
@given(bend=st.floats(-80.0, 80.0))
def test_random_bend_angles(bend):
    if abs(bend) < 1.0:
        bend = 1.0
    _check_pipeline(two_planes(bend_deg=bend), L=0.35, D=0.15, crit=0.5)


@settings(max_examples=3, deadline=None, derandomize=True)
@given(a=st.floats(0.0, 0.4))
def test_small_lattice_stl_is_watertight(a):
    tris = grid_tris(4, 4, size=0.5, z=lambda x, y: a * np.sin(x) * np.sin(y))
    _check_pipeline(tris, L=0.5, D=0.4, crit=0.8, with_stl=True)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.01, 0.6))
def test_struts_within_finds_the_pairs_that_every_pair_checked_finds(seed, reach):
    # Short struts with a few very long ones among them, as distorted cells give; some share nodes.
    rng = np.random.default_rng(seed)
    nodes = rng.uniform(0, 2, (120, 3))
    struts = rng.integers(0, 120, (150, 2))
    struts = struts[struts[:, 0] != struts[:, 1]]
    near = rng.integers(0, 120, (100, 1))
    struts = np.vstack([struts, np.hstack([near, (near + 1) % 120])])
    pairs, d = struts_within(nodes, struts, reach)
    i, j = np.triu_indices(len(struts), 1)
    a, b = struts[i], struts[j]
    share = (a[:, :1] == b).any(axis=1) | (a[:, 1:] == b).any(axis=1)
    every = segment_segment_distance(nodes[a[:, 0]], nodes[a[:, 1]], nodes[b[:, 0]], nodes[b[:, 1]])
    want = ~share & (every <= reach)
    assert {tuple(p) for p in pairs.tolist()} == {(int(x), int(y)) for x, y in zip(i[want], j[want], strict=True)}
    assert np.allclose(np.sort(d), np.sort(every[want]))


def test_exact_rows_finds_each_point_once_bit_for_bit():
    pts = np.array([[0.0, 1.0, 2.0], [0.1, 0.2, 0.3], [0.1, 0.2, 0.3], [-0.0, 5.0, 1e-300], [1.0, 1.0, 1.0]])
    q = np.array([[[0.0, 1.0, 2.0], [0.0, 5.0, 1e-300]], [[0.1, 0.2, 0.3], [1.0, 1.0, np.nextafter(1.0, 2.0)]]])
    assert exact_rows(pts, q).tolist() == [[0, 3], [-1, -1]]  # -0.0 is 0.0; a repeated point is not one place; one ulp is another point
    assert exact_rows(np.zeros((0, 3)), q).tolist() == [[-1, -1], [-1, -1]]
