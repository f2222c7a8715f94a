"""Skins: face sheets on a panel, a closed part lightened inside its own skin, drain holes."""

from __future__ import annotations

import shutil
import subprocess

import igl
import numpy as np
import pytest
import trimesh

from cqcell.config import Config
from cqcell.pipeline import run
from cqcell.skin import _refine, along_columns, drain_points, planar_regions, refine, slab_mesh
from cqcell.surface.topology import Surface

from .conftest import admesh_fields, grid_tris, write_binary_stl

SIDE, CELL, T, D = 24.0, 6.0, 1.0, 0.8


def _winding(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    return igl.winding_number(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64), np.asarray(points, float))


@pytest.fixture(scope="module")
def panel(tmp_path_factory):
    """A flat 24 x 24 panel with 1 mm skins on both sides of a 6 mm layer, built to STEP and STL."""
    tmp = tmp_path_factory.mktemp("panel")
    stl = write_binary_stl(tmp / "panel.stl", grid_tris(8, 8, SIDE / 8))
    cfg = Config(cell_size=CELL, offset=CELL, skin=T, inner_skin=T, strut_diameter=D)
    return run(str(stl), cfg, tmp / "out", figures=False)


def test_panel_skins_have_the_analytic_volume(panel):
    sk = panel.report["skins"]
    assert [s["name"] for s in sk["slabs"]] == ["outer skin", "inner skin"]
    # Each skin is the panel's area times its thickness.
    assert sk["skin_volume"] == pytest.approx(2 * SIDE * SIDE * T, rel=1e-9)
    assert sk["free_space_volume"] == pytest.approx(SIDE * SIDE * (CELL - 2 * T), rel=1e-9)
    assert 0 < sk["relative_density"] < 0.5
    assert sk["total_volume"] == pytest.approx(sk["skin_volume"] + sk["lattice_volume"])
    assert sk["mass_g"] == pytest.approx(sk["total_volume"] * 1e-3 * 4.43)


def test_panel_is_one_valid_solid_and_one_watertight_shell(panel):
    assert panel.stl_check.ok and panel.stl_check.bodies == 1 and panel.stl_check.cavities == 0
    chk = panel.report["brep"]["step_reimport"]
    assert chk["ok"] and chk["solids"] == 1
    assert panel.solid.volume == pytest.approx(panel.stl_check.volume, rel=5e-3)
    # The skins are merged faces, not one per triangle: six each.
    assert panel.report["skins"]["skin_faces"] == 12


def test_nothing_protrudes_past_a_skin_and_the_skins_are_solid(panel):
    mesh = panel.stl_mesh
    u = np.linspace(0.05 * SIDE, 0.95 * SIDE, 25)
    x, y = (a.ravel() for a in np.meshgrid(u, u))
    for z, inside in ((-0.25 * T, False), (CELL + 0.25 * T, False), (0.5 * T, True), (CELL - 0.5 * T, True)):
        w = _winding(mesh, np.column_stack([x, y, np.full_like(x, z)]))
        assert np.all(w > 0.5) if inside else np.all(w < 0.5), z
    assert mesh.bounds[0, 2] >= -1e-6 and mesh.bounds[1, 2] <= CELL + 1e-6


def test_panel_nodes_sit_inside_their_skins(panel):
    g = panel.graph
    z = g.nodes[:, 2]
    on_outer, on_inner = g.height <= 1e-9, g.height >= 1 - 1e-9
    assert on_outer.any() and on_inner.any()
    assert np.all(z[on_outer] > 0) and np.all(z[on_inner] < CELL)
    # No strut lies in a skin: the skin replaces them.
    h = g.height[g.struts]
    assert not np.any(np.all(h <= 1e-9, axis=1)) and not np.any(np.all(h >= 1 - 1e-9, axis=1))


def test_panel_passes_admesh_and_prusa_slicer(panel, tmp_path):
    stl = panel.files["lattice.stl"]
    if shutil.which("admesh") is None:
        pytest.skip("admesh is not installed (Debian package admesh; .ci/run installs it)")
    fields = admesh_fields(stl)
    assert fields["Number of parts"] == "1"
    for key in ("Edges fixed", "Facets removed", "Facets added", "Facets reversed", "Degenerate facets"):
        assert fields[key] == "0", (key, fields)
    if shutil.which("prusa-slicer") is None:
        pytest.skip("prusa-slicer is not installed (Debian package prusa-slicer; .ci/run installs it)")
    gcode = tmp_path / "panel.gcode"
    done = subprocess.run(["prusa-slicer", "--export-gcode", str(stl), "--output", str(gcode)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert gcode.stat().st_size > 10_000


def test_a_skin_thinner_than_half_a_strut_is_refused(tmp_path, cli, capsys):
    stl = write_binary_stl(tmp_path / "p.stl", grid_tris(4, 4, 6.0))
    status = cli("run", stl, "--cell-size", 6, "--offset", 6, "--skin", 0.3, "--strut-diameter", 0.8, "--out", tmp_path / "o", "-q")
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("error:") and "--skin 0.44 or more" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_skin_time_limit_that_is_not_positive_is_refused(tmp_path, cli, capsys):
    stl = write_binary_stl(tmp_path / "p.stl", grid_tris(4, 4, 6.0))
    status = cli("run", stl, "--cell-size", 6, "--offset", 6, "--skin", 1, "--skin-time-limit", 0, "--out", tmp_path / "o", "-q")
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("error: --skin-time-limit must be a positive number of seconds")
    assert "leave it out for 10 times" in err[0] and not (tmp_path / "o").exists()


def test_core_is_refused_on_an_open_surface(tmp_path, cli, capsys):
    stl = write_binary_stl(tmp_path / "p.stl", grid_tris(4, 4, 6.0))
    status = cli("run", stl, "--cell-size", 6, "--offset", 6, "--skin", 1, "--core", "hollow", "--out", tmp_path / "o", "-q")
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err[0].startswith("error: --core applies to closed parts")


def test_slab_of_a_curved_surface_follows_it_and_is_closed():
    """A half cylinder's skin: refined until its outer face is within 5 % of the skin of the surface; volume as analytic."""
    from cqcell.shapes import half_cylinder

    R, H = 10.0, 20.0
    m = trimesh.Trimesh(*trimesh.triangles.to_kwargs(half_cylinder(R, H)).values())
    m.merge_vertices()
    surf = Surface(np.asarray(m.vertices), np.asarray(m.faces)[:, ::-1])  # wound towards the layer, inwards
    n = 12  # a structured quad mesh on the half cylinder (axis y), 12 x 6
    th, y = np.meshgrid(np.linspace(0, np.pi, n + 1), np.linspace(0, H, 7), indexing="ij")
    pts = np.column_stack([R * np.cos(th.ravel()), y.ravel(), R * np.sin(th.ravel())])
    idx = np.arange(len(pts)).reshape(n + 1, 7)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    inward = -pts * np.array([1, 0, 1]) / R
    q = quads[0]
    if np.dot(np.cross(pts[q[1]] - pts[q[0]], pts[q[2]] - pts[q[0]]), inward[q[0]]) < 0:
        quads = quads[:, ::-1]  # wound towards the layer, as the pipeline winds them
    layers = [pts + 3.0 * inward]
    refined = refine(surf, pts, [quads, np.zeros((0, 3), np.int64)], 0.0, most=2)  # two splits
    slab = slab_mesh(surf, refined, pts, layers, 3.0, 0.0, 1.0)
    assert slab.is_watertight and slab.volume > 0
    exact = 0.5 * np.pi * (R**2 - (R - 1.0) ** 2) * H
    assert slab.volume == pytest.approx(exact, rel=2e-3)
    assert along_columns(pts, layers, 3.0, 1.5) == pytest.approx(pts + 1.5 * inward)


def _box_slab(splits: int) -> tuple[np.ndarray, trimesh.Trimesh]:
    """Half sizes (3,) of a 4 x 3 x 2 box, and its slab between depths 0.2 and 0.4, refined ``splits`` times.

    Every node's column leaves every face it lies on, so a column at an edge or a corner runs along the bisector.
    """
    a = np.array([2.0, 1.5, 1.0])
    box = trimesh.creation.box(2 * a).subdivide()
    pts, faces = np.asarray(box.vertices), np.asarray(box.faces)
    surf = Surface(pts, faces[:, ::-1])  # wound towards the layer, inwards
    on = np.abs(np.abs(pts) - a) < 1e-9  # the faces each node lies on
    offset = 0.5
    layers = [pts - offset * np.sign(pts) * on]
    refined = refine(surf, pts, [faces[:, ::-1]], -1.0, most=splits)  # split whatever the chord error
    return a, slab_mesh(surf, refined, pts, layers, offset, 0.2, 0.4)


def test_slab_points_refined_on_a_crease_stay_inside_a_box():
    """Midpoints on a box's edges, offset along one face's normal, slide along the other face; they must end inside."""
    a, slab = _box_slab(1)
    v = np.asarray(slab.vertices)
    assert slab.is_watertight
    # Distance from the box's boundary: every vertex at least the slab's near depth inside it.
    assert (a - np.abs(v)).min(axis=1).min() >= 0.2 - 1e-9


def test_slab_of_a_box_between_two_depths_is_the_box_shrunk_by_each():
    """Refined points next to a box's edges stay on the offset planes: the slab is exactly the box shrunk by 0.2 less the box shrunk by 0.4."""
    a, slab = _box_slab(2)
    v = np.asarray(slab.vertices)
    n = len(v) // 2
    # Each face's vertices at their own depth from the box's boundary, and the volume between the two shrunk boxes.
    assert (a - np.abs(v[:n])).min(axis=1) == pytest.approx(np.full(n, 0.2), abs=1e-9)
    assert (a - np.abs(v[n:])).min(axis=1) == pytest.approx(np.full(n, 0.4), abs=1e-9)
    assert slab.volume == pytest.approx(np.prod(2 * (a - 0.2)) - np.prod(2 * (a - 0.4)), rel=1e-9)


def test_refinement_keeps_shared_midpoints():
    quads = np.array([[0, 1, 2, 3], [1, 4, 5, 2]])
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]], float)
    p, f, _ = _refine(pts, [quads], 2)
    m = trimesh.Trimesh(p, f, process=False)
    # Each level splits a triangle in four and shares every new midpoint with the neighbour.
    assert len(f) == 4 * 16 and len(p) == len(np.unique(np.round(p, 12), axis=0))
    assert m.area == pytest.approx(2.0)


def test_planar_regions_merge_a_box_to_six_faces():
    box = trimesh.creation.box((3, 2, 1)).subdivide().subdivide()
    regions = planar_regions(np.asarray(box.vertices), np.asarray(box.faces), 1e-9)
    assert len(regions) == 6
    assert all(len(loops) == 1 for _, _, loops, _, _ in regions)


def test_drain_points_sit_low_and_apart():
    g = np.linspace(-10, 10, 21)
    x, y = np.meshgrid(g, g)
    floor = np.column_stack([x.ravel(), y.ravel(), 0.01 * (x.ravel() ** 2 + y.ravel() ** 2) / 100])
    pts = drain_points(floor, 2, 0.5)
    assert len(pts) == 2 and np.all(pts[:, 2] <= 0.5)
    assert np.linalg.norm(pts[0, :2] - pts[1, :2]) > 5


def test_drain_points_on_a_ring_shaped_floor_sit_on_the_ring_and_apart():
    # A torus lying flat: the lowest band is a ring, with nothing near its middle (it used to fail on an empty choice).
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    floor = np.column_stack([10 * np.cos(t), 10 * np.sin(t), np.zeros_like(t)])
    pts = drain_points(floor, 2, 0.5)
    assert len(pts) == 2 and np.allclose(np.hypot(pts[:, 0], pts[:, 1]), 10)
    assert np.linalg.norm(pts[0, :2] - pts[1, :2]) == pytest.approx(20, rel=1e-3)


@pytest.fixture(scope="module")
def lightened(tmp_path_factory):
    """A filleted box lightened with a hollow core behind 1 mm skins, drained by two 2 mm holes."""
    import cadquery as cq

    tmp = tmp_path_factory.mktemp("box")
    box = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    step = tmp / "box.step"
    cq.exporters.export(box, str(step))
    cfg = Config(cell_size=8, offset=4, skin=T, core="hollow", drain_holes=2.0, strut_diameter=0.6)
    return run(str(step), cfg, tmp / "out", figures=False), box.val().Volume()


def test_a_skins_boolean_past_its_time_limit_stops_the_run_with_exit_2(tmp_path, cli, capsys):
    import cadquery as cq

    step = tmp_path / "box.step"
    cq.exporters.export(cq.Workplane("XY").box(40, 30, 20).edges().fillet(5), str(step))
    args = ["--cell-size", 8, "--offset", 4, "--skin", T, "--drain-holes", 2, "--strut-diameter", 0.6, "--skin-time-limit", 0.5]
    status = cli("run", step, *args, "--out", tmp_path / "o", "-q")
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("error:"), err
    assert "ran past 0.5 s" in err[0] and "--stl-only" in err[0] and "a --skin-time-limit above 0.5" in err[0]
    assert not (tmp_path / "o").exists()


def _rounded_box(a: float, b: float, c: float, r: float) -> float:
    """Volume of an a x b x c box whose edges are rounded with radius r (a box swept by a ball)."""
    x, y, z = a - 2 * r, b - 2 * r, c - 2 * r
    return x * y * z + 2 * r * (x * y + y * z + z * x) + np.pi * r * r * (x + y + z) + 4 / 3 * np.pi * r**3


def test_lightened_box_is_one_valid_solid_open_to_the_outside(lightened):
    res, part = lightened
    assert res.report["brep"]["step_reimport"]["ok"] and res.report["brep"]["step_reimport"]["solids"] == 1
    c = res.stl_check
    # One connected watertight surface: the drain holes open the core and the lattice's space.
    assert c.ok and c.bodies == 1 and c.cavities == 0
    sk = res.report["skins"]
    assert len(sk["drain_holes"]) == 2
    assert sk["total_volume"] <= 0.6 * part
    assert sk["part_volume"] == pytest.approx(part, rel=2e-3)
    assert sk["weight_saved"] >= 0.4


def test_lightened_box_cavity_and_skin(lightened):
    res, _ = lightened
    sk = res.report["skins"]
    core = next(s for s in sk["slabs"] if s["name"] == "hollow core")
    # The core is the box offset inwards by the layer: 32 x 22 x 12 rounded with radius 1.
    assert core["volume"] == pytest.approx(_rounded_box(32, 22, 12, 1), rel=1e-2)
    mesh = res.stl_mesh
    # The skin is solid at its mid-depth on every flat face, and nothing sticks out a quarter skin beyond it.
    u = np.linspace(-12, 12, 9)
    pts_in = np.array([[x, y, 10 - 0.5 * T] for x in u for y in np.linspace(-8, 8, 5)])
    pts_out = pts_in + [0, 0, 0.75 * T]
    assert np.all(_winding(mesh, pts_in) > 0.5)
    assert np.all(_winding(mesh, pts_out) < 0.5)


def test_lightened_step_part_keeps_its_cad_faces(lightened):
    # The box's fillets are quarter cylinders and its corners eighth spheres of radius 5: on a STEP input they stay
    # those faces in the lightened part's STEP file, with their exact areas, instead of facets of the tessellation.
    import cadquery as cq
    from OCP.BRepAdaptor import BRepAdaptor_Surface

    res, part = lightened
    assert res.report["skins"]["outer_faces"] == "cad"
    assert res.report["skins"]["part_volume"] == pytest.approx(part, rel=1e-9)
    shape = cq.importers.importStep(str(res.files["lattice.step"]))
    cylinders = [f for f in shape.faces("%CYLINDER").vals() if abs(f._geomAdaptor().Cylinder().Radius() - 5) < 1e-9]
    # Node spheres split at their seams read back on trimmed copies of the sphere: the adaptor sees through both.
    spheres = [f for f in shape.faces("%SPHERE").vals() if abs(BRepAdaptor_Surface(f.wrapped).Sphere().Radius() - 5) < 1e-9]
    edges = 4 * (30 + 20 + 10)  # the straight length of the box's twelve rounded edges
    assert sum(f.Area() for f in cylinders) == pytest.approx(0.5 * np.pi * 5 * edges, rel=1e-7)
    assert sum(f.Area() for f in spheres) == pytest.approx(4 * np.pi * 25, rel=1e-7)
    top = [f for f in shape.faces("%PLANE").vals() if abs(f.Center().z - 10) < 1e-9]
    assert sum(f.Area() for f in top) == pytest.approx(30 * 20, rel=1e-9)  # the flat top within its fillets
    # The skin's inner face is OCCT's offset of those faces: fillets of radius 5 - T, a top T below the top, less
    # where the lattice's struts and nodes join it.
    assert res.report["skins"]["inner_faces"] == "cad"
    inner = [f for f in shape.faces("%CYLINDER").vals() if abs(f._geomAdaptor().Cylinder().Radius() - (5 - T)) < 1e-9]
    assert 0 < sum(f.Area() for f in inner) < 0.5 * np.pi * (5 - T) * edges
    under = [f for f in shape.faces("%PLANE").vals() if abs(f.Center().z - (10 - T)) < 1e-9 and f.normalAt().z < -0.999]
    assert 0 < sum(f.Area() for f in under) < 30 * 20
    # The STL's skin is bounded by the same offset, tessellated: its volume is the STEP's.
    assert res.stl_mesh.volume == pytest.approx(res.report["brep"]["step_reimport"]["volume"], rel=2e-3)


def test_inner_offset_of_a_cad_part_is_exact_or_refused():
    import cadquery as cq

    from cqcell.cad.skin import exact_part, inner_offset
    from cqcell.cad.solids import is_valid, volume

    box = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    inner = inner_offset(exact_part([box.val()]), 1.0)
    assert is_valid(inner) and volume(inner) == pytest.approx(_rounded_box(38, 28, 18, 4), rel=1e-9)
    # A pocket's rim rounded at 1.5 cannot be offset by 2 into one valid solid: the caller keeps a faceted face.
    pocket = box.faces(">Z").workplane().rect(20, 10).cutBlind(-8).faces(">Z").edges().fillet(1.5)
    assert inner_offset(exact_part([pocket.val()]), 1.0) is not None
    assert inner_offset(exact_part([pocket.val()]), 2.0) is None


def test_a_lightened_mesh_part_has_a_faceted_skin(tmp_path):
    import cadquery as cq

    box = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    stl = tmp_path / "b.stl"
    cq.exporters.export(box, str(stl), tolerance=0.05)
    cfg = Config(cell_size=8, offset=4, skin=T, strut_diameter=0.6, stl_only=True)
    res = run(str(stl), cfg, None, figures=False)
    assert res.report["skins"]["outer_faces"] == "faceted: the input is a mesh"


def test_hollow_core_warns_without_drain_holes(tmp_path, caplog):
    import cadquery as cq

    box = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    step = tmp_path / "b.step"
    cq.exporters.export(box, str(step))
    cfg = Config(cell_size=8, offset=4, skin=T, core="hollow", strut_diameter=0.6, stl_only=True)
    res = run(str(step), cfg, None, figures=False)
    assert any("trapped" in r.getMessage() for r in caplog.records)
    assert res.stl_check.cavities == 2  # the core and the lattice's space, both closed


def test_a_pocketed_box_keeps_its_hollow_core_where_only_crowded_cells_are_left_out(tmp_path):
    """Cells left out because their struts crowd (beside the pocket's rim) keep a layer that holds: the core spans them.

    Such a part had been refused with --core hollow, and --core solid or a smaller --offset named as the way on,
    neither of which touched the crowding. The part is exported here: CadQuery lists a shape's STEP entities in
    another order in every process, and the lattice must not depend on it.
    """
    import cadquery as cq

    box = cq.Workplane("XY").box(60, 40, 25).edges("|Z").fillet(8).faces(">Z").workplane().rect(30, 18).cutBlind(-10)
    box = box.faces(">Z").edges("not(<X or >X or <Y or >Y)").fillet(2)
    step = tmp_path / "pocketed_box.step"
    cq.exporters.export(box, str(step))
    cfg = Config(cell_size=6, offset=4, skin=T, core="hollow", drain_holes=2.0, stl_only=True)
    res = run(str(step), cfg, None, figures=False)
    assert res.report["lattice"]["elements_left_out_crowded"] > 0  # the case at hand
    sk = res.report["skins"]
    core = next(s for s in sk["slabs"] if s["name"] == "hollow core")
    assert core["volume"] > 0.3 * sk["part_volume"]
    assert res.stl_mesh.is_watertight and res.stl_check.ok
    assert res.stl_check.cavities == 0  # the drain holes open the core and the lattice's space
    assert 0.5 < sk["weight_saved"] < 0.8


def test_cqcell_lighten_plugin_takes_the_part_on_the_stack():
    import cadquery as cq

    import cqcell.api  # noqa: F401  (registers the plugins)

    part = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    lat = part.cqcellLighten(skin=T, cell_size=8, offset=4, strut_diameter=0.6, stl_only=True)
    sk = lat.report["skins"]
    assert [s["name"] for s in sk["slabs"]] == ["lattice space"]  # solid core by default
    assert sk["part_volume"] == pytest.approx(part.val().Volume(), rel=2e-3)
    assert 0 < sk["weight_saved"] < 1 and lat.stl_mesh.is_watertight


def test_pinch_vertices_are_dropped():
    from cqcell.skin import without_pinches

    # Two squares that touch at one corner (node 2): a slab over them would share a wall edge four ways.
    quads = np.array([[0, 1, 2, 3], [2, 4, 5, 6]])
    kept = without_pinches([quads, np.zeros((0, 3), np.int64)])
    assert len(kept[0]) == 0
    grid = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])  # sharing an edge: nothing to drop
    assert len(without_pinches([grid])[0]) == 2


def test_drain_holes_are_refused_on_an_open_surface(tmp_path, cli, capsys):
    stl = write_binary_stl(tmp_path / "p.stl", grid_tris(4, 4, 6.0))
    status = cli("run", stl, "--cell-size", 6, "--offset", 6, "--skin", 1, "--drain-holes", 2, "--out", tmp_path / "o", "-q")
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("error: --drain-holes drains")


def _plate_with_bolt_holes():
    # Near the holes the lattice's space meets itself in coplanar sheets; float32 used to join their vertex copies.
    import cadquery as cq

    return cq.Workplane().box(80, 50, 8).edges("|Z").fillet(4).faces(">Z").workplane().rect(60, 30, forConstruction=True).vertices().hole(6)


def _filleted_bracket_with_holes():
    # In its corners the union closed off 18 slivers of the lattice's space: 19 parts to admesh.
    import cadquery as cq

    outline = [(0, 0), (60, 0), (60, 8), (8, 8), (8, 40), (0, 40)]
    bracket = cq.Workplane("XZ").polyline(outline).close().extrude(-30).edges("|Y").fillet(2)
    return bracket.faces("<Z").workplane(centerOption="CenterOfBoundBox").pushPoints([(15, 0), (-15, 0)]).hole(6)


@pytest.mark.skipif(shutil.which("admesh") is None, reason="admesh is not installed (apt-get install admesh)")
@pytest.mark.parametrize("make", [_plate_with_bolt_holes, _filleted_bracket_with_holes], ids=["plate", "bracket"])
def test_a_cad_part_inside_its_skin_is_one_part_that_admesh_leaves_alone(tmp_path, make):
    import cadquery as cq

    step = tmp_path / "part.step"
    cq.exporters.export(make(), str(step))
    cfg = Config(cell_size=5, offset=2.5, skin=T, drain_holes=2.0, stl_only=True)
    res = run(str(step), cfg, tmp_path / "out", figures=False)
    assert res.report["stl"]["ok"] and res.report["stl"]["cavities"] == 0
    fields = admesh_fields(tmp_path / "out" / "lattice.stl")
    assert fields["Number of parts"] == "1"
    for name in ("Edges fixed", "Facets removed", "Facets added", "Facets reversed", "Backwards edges", "Normals fixed"):
        assert fields[name] == "0", name


def test_cavity_floors_are_the_lowest_points_of_the_voids():
    import trimesh

    from cqcell.mesh_out.stl import cavity_floors

    outer = trimesh.creation.box((10, 10, 10))
    voids = [trimesh.creation.icosphere(2, 1.0), trimesh.creation.box((2, 2, 2))]
    voids[0].apply_translation((2, 2, -1))
    voids[1].apply_translation((-2, -2, 3))
    for v in voids:
        v.invert()  # wound inwards: a void in the solid
    mesh = trimesh.util.concatenate([outer, *voids])
    got = cavity_floors(mesh)
    assert len(got) == 2
    assert sorted(got[:, 2].round(6).tolist()) == [-2.0, 2.0]
    assert len(cavity_floors(outer)) == 0
