"""``--trim``: node spheres and strut ends cut back to the cells' envelope, piece by piece."""

from __future__ import annotations

import numpy as np
import pytest

import cqcell
from cqcell.truss.trim import _node_planes, envelope_faces


def _plate_face():
    import cadquery as cq

    return cq.Workplane().box(24, 24, 4).faces(">Z").val()  # the top face: z = 2, 24 x 24


LO, HI = np.array([-12.0, -12.0, 2.0]), np.array([12.0, 12.0, 6.0])  # the face and a 4 mm layer on it


def _tessellated(shape, tol=1e-3):
    vs, _ = shape.tessellate(tol, 0.1)
    return np.array([v.toTuple() for v in vs])


@pytest.fixture(scope="module")
def plate_thesis():
    return cqcell.lattice(_plate_face(), cell_size=6, offset=4, cell="thesis", strut_diameter=0.76, trim=True)


def test_trimmed_plate_stays_inside_its_layer(plate_thesis):
    lat = plate_thesis
    m = lat.stl_mesh
    eps = 1e-5
    # Nothing beyond the surface, its edges or the outer offset, in the STL and in the STEP solid.
    assert np.all(m.vertices.min(0) >= LO - eps) and np.all(m.vertices.max(0) <= HI + eps)
    p = _tessellated(lat.val())
    assert np.all(p.min(0) >= LO - 2e-3) and np.all(p.max(0) <= HI + 2e-3)
    # ... and it reaches them: the spheres and struts on the face are cut flat there, not shrunk away.
    np.testing.assert_allclose(m.bounds, [LO, HI], atol=eps)
    rep = lat.report
    assert rep["stl"]["ok"] and rep["stl"]["method"] == "stitched"
    assert lat.val().isValid() and len(lat.val().Solids()) == 1
    assert abs(rep["brep"]["stl_volume_over_step"] - 1) < 0.01
    # The struts in the face are half cylinders, those along its edges quarter cylinders: both engines agree.
    assert rep["trim"]["struts_in_envelope"] > 0 and rep["trim"]["on"] and not rep["trim"]["default"]


def test_trim_cuts_only_what_stands_out(plate_thesis):
    untrimmed = cqcell.lattice(_plate_face(), cell_size=6, offset=4, cell="thesis", strut_diameter=0.76, stl_only=True)
    m0, m1 = untrimmed.stl_mesh, plate_thesis.stl_mesh
    # Without --trim the node spheres stand out below the face and past its edges (the test can fail).
    assert m0.vertices[:, 2].min() < LO[2] - 0.3 and m0.vertices[:, 0].max() > HI[0] + 0.3
    assert untrimmed.report["trim"] == {"on": False, "default": True}
    # What the cut removes lies outside the layer: the part of the untrimmed lattice inside it is the trimmed one.
    import manifold3d as m3

    box = m3.Manifold.cube((HI - LO).tolist()).translate(LO.tolist())
    inside = m3.Manifold(m3.Mesh(vert_properties=np.asarray(m0.vertices, np.float32), tri_verts=np.asarray(m0.faces, np.uint32))) ^ box
    assert abs(inside.volume() - m1.volume) < 0.01 * m1.volume


def test_closed_part_trimmed_keeps_inside():
    import cadquery as cq

    box = cq.Workplane().box(20, 16, 12).val()
    lat = cqcell.lattice(box, cell_size=4, offset=2.5, cell="bcc", strut_diameter=0.5, stl_only=True, trim=True)
    rep = lat.report
    assert rep["trim"]["on"] and not rep["trim"]["default"] and rep["trim"]["at"] == ["side", "surface", "outer"]
    half = np.array([10.0, 8.0, 6.0])
    v = lat.stl_mesh.vertices
    assert np.all(np.abs(v) <= half + 1e-5)  # no bump on the part's outer faces
    assert np.isclose(np.abs(v).max(axis=0), half, atol=1e-5).all()  # the lattice still meets them
    assert rep["stl"]["ok"]


def test_envelope_of_one_hex_and_reflex_creases():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    corners, inward = envelope_faces(pts, np.arange(8)[None], np.zeros((0, 6), np.int64), hex_layer=np.zeros(1, int))
    assert len(corners) == 6
    centroid = pts[corners].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", inward, 0.5 - centroid) > 0)  # every normal points into the cell
    v, feet = np.zeros(3), np.zeros((3, 3))
    # A convex corner (the inside of a box): faces on x = 0 and z = 0 sharing an edge; two cuts, each keeping its half-space.
    P = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1], [1, 0, 0], [1, 1, 0]], float)
    quads = np.array([[0, 1, 2, 3], [0, 4, 5, 1]])
    convex = _node_planes(v, np.array([[1.0, 0, 0], [0, 0, 1.0]]), feet[:2], quads, P[quads].mean(axis=1), P)
    assert sorted(len(c) for c in convex) == [1, 1]
    # A reflex crease (a bracket's inner corner seen from the layer): one cut keeping the union of both.
    reflex = _node_planes(v, np.array([[1.0, 0, 0], [0, 0, 1.0]]), feet[:2], quads, -P[quads].mean(axis=1), -P)
    assert [len(c) for c in reflex] == [2]
    # A hole's rim: walls x = 0 (y < 0) and y = 0 (x < 0) meet at a reflex edge round the hole x, y < 0; the top
    # face z = 0 next to the second wall passes behind the first wall's plane, but meets no wall at a reflex edge.
    P = np.array([[0, 0, 0], [0, -1, 0], [0, -1, -1], [0, 0, -1], [-1, 0, 0], [-1, 0, -1], [-1, 1, 0], [0, 1, 0]], float)
    normals = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])
    quads = np.array([[0, 1, 2, 3], [0, 3, 5, 4], [0, 4, 6, 7]])
    rim = _node_planes(v, normals, feet, quads, P[quads].mean(axis=1), P)
    assert sorted(len(c) for c in rim) == [1, 2]
    top = next(c for c in rim if len(c) == 1)
    np.testing.assert_allclose(top[0], [0, 0, -1, 0])  # the top face is a cut of its own: nothing stands above it


def test_a_face_collapsed_onto_its_shared_edge_keeps_the_planes_apart(recwarn):
    """A squeezed cell's face whose corners all lie on the edge it shares (seen on a filleted L-bracket) has no
    direction away from that edge: it joins no crease, and no NaN is computed on the way."""
    v, feet = np.zeros(3), np.zeros((2, 3))
    P = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1], [0, 0.5, 0]], float)
    faces = np.array([[0, 1, 2, 3], [0, 4, 1, -1]])  # the second: a triangle flat on the first's edge 0-1
    centroids = np.array([P[[0, 1, 2, 3]].mean(axis=0), P[[0, 4, 1]].mean(axis=0)])
    planes = _node_planes(v, np.array([[1.0, 0, 0], [0, 0, 1.0]]), feet, faces, centroids, P)
    assert sorted(len(c) for c in planes) == [1, 1]
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_trimmed_piece_keeps_exactly_its_kept_side():
    from cqcell.cad.solids import strut_solid, trimmed, volume

    # A strut of radius 0.1 from x = 0 to 1, centre 2.5 deep in the removed side of the plane z = 2.5 (twice its size):
    # every bit of it goes, however far its centre lies from the plane.
    p0, p1, r = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), 0.1
    size = 1 + 2 * r
    piece = strut_solid(p0, p1, r, r)
    assert volume(trimmed(piece, [np.array([[0, 0, 1.0, 2.5]])], 0.5 * (p0 + p1), size)) < 1e-9
    # Its centre 2.5 inside the kept side z >= -2.5: the whole strut stays.
    whole = np.pi * r**2
    assert abs(volume(trimmed(piece, [np.array([[0, 0, 1.0, -2.5]])], 0.5 * (p0 + p1), size)) - whole) < 1e-6 * whole
    # A reflex cut (union of z >= 2.5 and y >= 2.5) removes it all too, and one through its axis halves it.
    reflex = np.array([[0, 0, 1.0, 2.5], [0, 1.0, 0, 2.5]])
    assert volume(trimmed(piece, [reflex], 0.5 * (p0 + p1), size)) < 1e-9
    assert abs(volume(trimmed(piece, [np.array([[0, 0, 1.0, 0.0]])], 0.5 * (p0 + p1), size)) - whole / 2) < 1e-6 * whole


def test_trimmed_hub_whose_cut_parts_a_strut_from_its_node():
    from OCP.TopAbs import TopAbs_SOLID

    from cqcell.cad.fuse import build_hub
    from cqcell.cad.solids import count, is_valid, volume
    from cqcell.errors import CadError

    # A sphere at the origin with two half-struts along x. A plane from the far end of the first runs just
    # above its axis: 0.10 above it at the middle disc (x = 1), 0.16 at the sphere (x = 0.24), with radius 0.14.
    # What is left of that half-strut is a wedge that thins out before the sphere: a solid of its own, held
    # by its middle disc, which the strut's other half shares.
    r = 0.14

    def plane(n, p):
        n = np.asarray(n, float) / np.linalg.norm(n)
        return np.r_[n, n @ p][None]

    cut = plane([0.06 / 0.76, 0, 1.0], [1.0, 0, 0.10])
    sphere = (np.zeros(3), 0.3, None, [])
    wedge = (np.array([1.0, 0, 0]), np.array([0.24, 0, 0]), r, r, [cut])
    other = (np.array([-1.0, 0, 0]), np.array([-0.24, 0, 0]), r, r)
    hub = build_hub([sphere], [wedge, other], 1e-6)
    assert count(hub, TopAbs_SOLID) == 2 and is_valid(hub)
    alone = build_hub([sphere], [other], 1e-6)
    assert volume(hub) > volume(alone) + 1e-4
    # A crumb that touches no middle disc is not a hub: a strut inside the hub, from node to node, of which two
    # planes keep only a ridge in the middle (z >= 0.1 + 0.2 |x - 0.8|), clear of both spheres.
    cuts = [plane([-0.2, 0, 1.0], [0.8, 0, 0.1]), plane([0.2, 0, 1.0], [0.8, 0, 0.1])]
    crumb = (np.zeros(3), np.array([1.6, 0, 0]), r, r, cuts)
    with pytest.raises(CadError):
        build_hub([sphere, (np.array([1.6, 0, 0]), 0.3, None, [])], [crumb], 1e-6)


@pytest.mark.slow
def test_bolt_hole_plate_is_trimmed_by_default(tmp_path, capsys):
    """The bolt-hole plate of the real-parts corpus, a closed part: trimmed without asking, stitched, inside its faces.

    Its corners are left out (the layers from three faces squeeze them), so the cut there must come from the
    surface itself, not from cells that are no longer there; the rims of its holes meet the top at convex edges.
    """
    import json

    import cadquery as cq
    import trimesh

    from cqcell.cli import main

    p = cq.Workplane().box(80, 60, 6)
    p = p.faces(">Z").workplane().rect(64, 44, forConstruction=True).vertices().hole(6.5)
    p = p.faces(">Z").workplane().pushPoints([(-15, 0), (15, 0)]).hole(6.5)
    stl = tmp_path / "plate.stl"
    cq.exporters.export(p, str(stl), tolerance=0.05, angularTolerance=0.2)
    out = tmp_path / "o"
    assert main(["run", str(stl), "--cell-size", "5", "--offset", "2.5", "--stl-only", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "untrimmed" not in err and "not used" not in err
    rep = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert rep["trim"]["on"] and rep["trim"]["default"] and rep["stl"]["ok"] and rep["stl"]["method"] == "stitched"
    v = trimesh.load(out / "lattice.stl").vertices
    assert np.all(np.abs(v) <= np.array([40.0, 30.0, 3.0]) + 1e-4)  # no bump on the top, the bottom or the sides
    np.testing.assert_allclose(np.abs(v).max(axis=0), [40.0, 30.0, 3.0], atol=1e-4)  # and the lattice reaches them


def test_panel_with_a_skin_is_trimmed_at_its_edges_and_outer_side_only():
    from cqcell.shapes import half_cylinder

    kw = dict(cell_size=0.4, offset=0.3, cell="bcc", strut_diameter=0.05, skin=0.05, stl_only=True)
    loose = cqcell.lattice(half_cylinder(radius=1, height=0.8), trim=False, **kw).stl_mesh.bounds
    lat = cqcell.lattice(half_cylinder(radius=1, height=0.8), **kw)  # with a skin, trimmed by default
    assert lat.report["trim"]["at"] == ["side", "outer"] and lat.report["trim"]["default"] and lat.report["stl"]["ok"]
    b = lat.stl_mesh.bounds
    # The half cylinder runs 0 <= y <= 0.8 with its edges on z = 0; the layer reaches radius 1.3.
    assert loose[0, 1] < -0.03 and loose[1, 1] > 0.83  # untrimmed, edge spheres stand out past the ends
    np.testing.assert_allclose([b[0, 1], b[1, 1], b[0, 2]], [0.0, 0.8, 0.0], atol=1e-5)
    assert np.all(np.abs(b[:, 0]) <= 1.3 + 1e-5) and b[1, 2] <= 1.3 + 1e-5


def test_a_node_takes_no_cut_from_faces_it_lies_behind_but_keeps_a_reflex_wing():
    from cqcell.truss.trim import _own_faces

    # The node's own face, a face of the layer grown from the wall's far side (behind which the node lies, no
    # shared edge), and the far wing of a reflex crease (behind it too, sharing an edge with the node's face).
    faces = np.array([[0, 1, 2, 3], [10, 11, 12, 13], [1, 2, 21, 20]])
    behind = np.array([False, True, True])
    assert _own_faces(faces, behind).tolist() == [True, False, True]
    assert _own_faces(faces[:2], np.array([True, True])).tolist() == [False, False]


def test_a_wall_two_layers_thick_keeps_its_trimmed_lattice_in_the_part():
    """A shelled box whose 2 mm walls take a 1 mm layer from each side: the two layers nearly meet in the wall.

    Cuts from the far layer's faces took away a node's own half; then the trimmed lattice held less than
    70 % of what the untrimmed one has inside the part.
    """
    import cadquery as cq
    import manifold3d as m3
    import trimesh

    part = cq.Workplane().box(16, 12, 8).faces(">Z").shell(-2)

    def solid(mesh):
        return m3.Manifold(m3.Mesh(vert_properties=np.asarray(mesh.vertices, np.float32), tri_verts=np.asarray(mesh.faces, np.uint32)))

    vs, fs = part.val().tessellate(1e-3, 0.1)
    inside = solid(trimesh.Trimesh([v.toTuple() for v in vs], fs))
    kw = dict(cell_size=2, offset=1, stl_only=True)
    loose = cqcell.lattice(part, trim=False, **kw).stl_mesh
    lat = cqcell.lattice(part, **kw)  # a closed part: trimmed by default
    assert lat.report["trim"]["on"] and lat.report["stl"]["ok"]
    m = lat.stl_mesh
    kept = (solid(loose) ^ inside).volume()
    assert abs((solid(m) ^ inside).volume() - m.volume) < 1e-3 * m.volume  # nothing stands out of the part
    assert m.volume > 0.8 * kept  # and what the cuts take is what stands out, not the nodes' own halves


def test_a_loose_piece_that_the_cuts_part_from_the_lattice_is_left_out(tmp_path):
    # fcc cells beside a hole of a filleted block: a trim cut parted a piece 0.17 across from both of its hubs, the
    # trimmed mesh held two bodies, and the run fell back to the untrimmed lattice.
    import cadquery as cq

    from cqcell.config import Config
    from cqcell.mesh_out.stl import check_mesh
    from cqcell.pipeline import Stage, run

    block = cq.Workplane().box(40, 30, 10).edges("|Z").fillet(4).faces(">Z").workplane().pushPoints([(-12, 0), (12, 0)]).hole(6)
    block = block.faces(">Z").edges().fillet(1)
    step = tmp_path / "block.step"
    cq.exporters.export(block, str(step))
    res = run(step, Config(cell="fcc", cell_size=5.0, offset=2.5, stl_only=True), None, until=Stage.LATTICE, figures=False)
    stl = res.report["stl"]
    assert res.report["trim"]["on"] and "failed" not in res.report["trim"]
    assert stl["method"] == "stitched" and stl["loose_removed"] >= 1
    check = check_mesh(res.stl_mesh, 1)
    assert check.ok and check.bodies == 1 and check.open_edges == 0


def test_a_tube_whose_two_layers_meet_in_its_wall_is_trimmed_into_its_two_pieces(tmp_path):
    """A 2 mm tube wall under 1.5 mm layers from both faces: the outer and the inner lattice touch only by node spheres.

    Untrimmed, the touching spheres make the two one solid; the trim cuts each back to its own far offset, so the
    trimmed mesh has two shells, one each side of the surface where the layers meet. It had been refused for them,
    and the run fell back to the untrimmed lattice and one batch union (174 s against 52 s on a taller tube).
    The hubs are split between the two, so that a boolean hub does not unite cut spheres that meet face to face.
    """
    import cadquery as cq
    import manifold3d as m3

    from cqcell.config import Config
    from cqcell.mesh_out.parted import trimmed_hubs
    from cqcell.pipeline import Stage, _trim_plan, hub_layout_of, run
    from cqcell.truss.hubs import pieces

    step = tmp_path / "tube.step"
    cq.exporters.export(cq.Workplane().circle(12).circle(10).extrude(20), str(step))
    res = run(step, Config(cell_size=5, offset=1.5, stl_only=True), None, until=Stage.LATTICE, figures=False)
    rep = res.report
    assert rep["trim"]["on"] and "failed" not in rep["trim"] and rep["trim"]["pieces_parted"] == 1
    assert rep["lattice"]["pieces"] == 2 and rep["stl"]["method"] == "stitched" and rep["stl"]["bodies"] == 2
    shells = res.stl_mesh.split(only_watertight=True)
    assert len(shells) == 2 and all(s.volume > 0 for s in shells)
    radius = sorted((np.hypot(*s.vertices[:, :2].T) for s in shells), key=np.mean)
    assert radius[0].max() < radius[1].min() + 0.01 and 10 < radius[0].max() < 12  # one each side of a faceted surface
    inner, outer = (
        m3.Manifold(m3.Mesh(vert_properties=np.asarray(s.vertices, np.float32), tri_verts=np.asarray(s.faces, np.uint32))) for s in shells
    )
    assert (inner ^ outer).volume() < 1e-6 * min(inner.volume(), outer.volume())  # they touch, and share no volume
    # The count itself: untrimmed one solid, trimmed two, from the same spheres and cuts.
    g = res.graph
    layout = hub_layout_of(res)
    assert pieces(len(g.nodes), g.struts, layout.labels) == 1
    plan = _trim_plan(res, layout)
    labels, count = trimmed_hubs(g.nodes, g.struts, layout, plan, res.config.segments)
    assert count == 2
    # Hubs that held spheres of both are split between them, and no strut changes from whole to cut.
    used = np.unique(g.struts)
    assert len(np.unique(labels[used])) > len(np.unique(layout.labels[used]))
    assert np.array_equal(labels[g.struts[:, 0]] != labels[g.struts[:, 1]], layout.split(g.struts))
