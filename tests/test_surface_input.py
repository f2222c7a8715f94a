"""STL readers, weld, topology and repairs (thesis §3.1)."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.errors import InputError, ReadError
from cqcell.shapes import plane_concave, two_planes
from cqcell.surface.load import load_surface, surface_from_triangles
from cqcell.surface.read import read_stl, weld

from .conftest import grid_tris, write_ascii_stl, write_binary_stl


def test_binary_ascii_and_solid_header_read_the_same(tmp_path):
    tris = grid_tris(3, 2)
    a = read_stl(write_binary_stl(tmp_path / "b.stl", tris))
    b = read_stl(write_ascii_stl(tmp_path / "a.stl", tris))
    c = read_stl(write_binary_stl(tmp_path / "s.stl", tris, header=b"solid exported by a CAD tool"))
    assert a.shape == b.shape == c.shape == (12, 3, 3)
    np.testing.assert_allclose(a, b, atol=1e-6)
    np.testing.assert_array_equal(a, c)


def test_weld_index_map_and_tolerance():
    tris = grid_tris(2, 1)  # 4 triangles, 12 corners, 6 distinct vertices
    tris[1, 0] += 1e-9  # nearly coincident corner
    v, f, index_map = weld(tris, tolerance=1e-6)
    assert len(v) == 6
    assert index_map.shape == (12,)
    np.testing.assert_array_equal(index_map.reshape(-1, 3), f)
    np.testing.assert_allclose(v[f], tris, atol=1e-8)
    v2, _, _ = weld(tris, tolerance=1e-12)
    assert len(v2) == 7  # below the tolerance the perturbed corner stays apart


def test_convex_and_concave_classification():
    s, _ = surface_from_triangles(two_planes())
    # The only crease of example 1 is concave on the offset (normal) side.
    assert np.count_nonzero(s.convexity == -1) == 1 and np.count_nonzero(s.convexity == 1) == 0
    crease = np.flatnonzero(s.convexity == -1)[0]
    assert s.dihedral[crease] == pytest.approx(np.radians(60), abs=1e-9)
    flipped, _ = surface_from_triangles(two_planes(), side=-1)
    assert np.count_nonzero(flipped.convexity == 1) == 1
    sc, _ = surface_from_triangles(plane_concave())
    assert np.all(sc.convexity[sc.convexity != 0] == -1) and np.count_nonzero(sc.convexity) == 16


def test_boundary_loops_and_adjacency():
    s, _ = surface_from_triangles(grid_tris(3, 3))
    assert len(s.boundary_loops) == 1 and len(s.boundary_loops[0]) == 12
    assert np.count_nonzero(s.boundary_edges) == 12
    assert s.vertex_faces.sum() == 3 * len(s.faces)
    assert np.all(s.edge_face_counts <= 2)


def test_repairs_are_counted(tmp_path, caplog):
    tris = grid_tris(3, 2)
    bad = np.concatenate([tris, tris[:2], [[tris[0, 0], tris[0, 0], tris[0, 1]]]])  # 2 duplicates, 1 sliver
    bad[3] = bad[3][::-1]  # one flipped triangle
    path = write_binary_stl(tmp_path / "r.stl", bad)
    with caplog.at_level("WARNING"):
        s, rep = load_surface(path)
    assert (rep.duplicate_triangles, rep.degenerate_triangles, rep.flipped_triangles) == (2, 1, 1)
    assert len(s.faces) == 12
    assert "2 duplicate" in caplog.text and "1 zero-area" in caplog.text and "re-wound 1" in caplog.text
    # After the repair every interior edge is traversed once each way.
    from cqcell.mesh.quality import conformity

    assert conformity(np.zeros((0, 4), int), s.faces, np.zeros(len(s.vertices), bool))["inconsistent_edges"] == 0


def test_welding_of_nearly_coincident_vertices_is_reported(tmp_path):
    tris = grid_tris(2, 2)
    tris[2, 1] += 1e-9
    _, rep = load_surface(write_binary_stl(tmp_path / "w.stl", tris))
    assert rep.welded_vertices == 1


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_bytes(b""), "empty"),
        (lambda p: p.write_text("solid x\nendsolid x\n"), "no triangles"),
        (lambda p: write_binary_stl(p, grid_tris(2, 2)).write_bytes(p.read_bytes()[:-20]), "truncated"),
        (lambda p: write_binary_stl(p, grid_tris(2, 2), count=99), "announces 99"),
        (lambda p: p.write_text("hello, this is not a mesh\n"), "not an STL"),
    ],
)
def test_bad_files(tmp_path, make, message):
    p = tmp_path / "bad.stl"
    make(p)
    with pytest.raises(ReadError, match=message):
        read_stl(p)


def test_nan_and_nonmanifold_and_degenerate(tmp_path):
    tris = grid_tris(2, 2)
    nan = tris.copy()
    nan[0, 0, 0] = np.nan
    with pytest.raises(ReadError, match="NaN"):
        read_stl(write_binary_stl(tmp_path / "n.stl", nan))
    fin = np.concatenate([tris, [[tris[0, 0], tris[0, 2], tris[0, 0] + [0, 0, 1.0]]]])  # on the interior diagonal
    s, rep = surface_from_triangles(fin)
    assert rep.nonmanifold_edges == 1 and "split 1 edge" in rep.message()
    assert s.edge_face_counts.max() == 2  # the fin and both sides of the diagonal now end in open edges
    assert s.boundary_edges.sum() == surface_from_triangles(tris)[0].boundary_edges.sum() + 2 + 3
    flat = np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 0, 0], [0, 0, 0], [1, 1, 0]]], float)
    with pytest.raises(InputError, match="no triangle of non-zero area"):
        surface_from_triangles(flat)


def test_a_clean_cad_part_needs_no_repair(caplog):
    # Its eight corner spheres each have a pole, which the kernel's tessellation samples as one point many times;
    # those triangles are the kernel's, and a user's clean part must not be reported as repaired.
    import cadquery as cq

    from cqcell.config import Config
    from cqcell.inputs import prepare

    part = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    p = prepare(part, Config(cell_size=8, offset=4))
    assert p.repairs.total == 0 and "repaired" not in caplog.text
    assert p.bodies[0].closed and p.bodies[0].volume == pytest.approx(part.val().Volume(), rel=2e-3)
