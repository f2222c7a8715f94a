"""Real parts: every reader, the closed-part side rule, local thinning, several bodies and face selection.

The parts are built here with CadQuery, as a user's CAD exports would be.
"""

from __future__ import annotations

import json

import cadquery as cq
import igl
import numpy as np
import pytest
import trimesh

from cqcell.cli import main
from cqcell.config import Config
from cqcell.inputs import prepare, read_input
from cqcell.pipeline import mesh_stage

from .conftest import DATA, admesh_fields, write_binary_stl


def _plate(holes: float = 6.5) -> cq.Workplane:
    """An 80 x 60 x 6 plate with a 4-hole bolt pattern and two more holes on the axis."""
    p = cq.Workplane().box(80, 60, 6)
    p = p.faces(">Z").workplane().rect(64, 44, forConstruction=True).vertices().hole(holes)
    return p.faces(">Z").workplane().pushPoints([(-15, 0), (15, 0)]).hole(holes)


def _stl(shape: cq.Workplane, path) -> str:
    cq.exporters.export(shape, str(path), tolerance=0.05, angularTolerance=0.2)
    return str(path)


def _winding(surface_tris: np.ndarray, points: np.ndarray) -> np.ndarray:
    m = trimesh.Trimesh(*trimesh.triangles.to_kwargs(surface_tris).values())
    m.merge_vertices()
    return igl.winding_number(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64), points)


@pytest.mark.parametrize("fmt", ["obj", "ply", "off", "3mf", "glb", "stl"])
def test_mesh_readers(tmp_path, fmt):
    box = trimesh.creation.box((3.0, 2.0, 1.0))
    path = tmp_path / f"box.{fmt}"
    data = box.export(file_type=fmt)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    inp = read_input(path, Config(cell_size=0.5, offset=0.2))
    assert inp.triangles.shape == (12, 3, 3)
    assert np.isclose(trimesh.Trimesh(**trimesh.triangles.to_kwargs(inp.triangles)).area, box.area)


def test_brep_readers_keep_face_ids(tmp_path):
    part = _plate()
    step, brep = tmp_path / "plate.step", tmp_path / "plate.brep"
    cq.exporters.export(part, str(step))
    part.val().exportBrep(str(brep))
    n_faces = len(part.val().Faces())
    for path in (step, brep):
        inp = read_input(path, Config(cell_size=4, offset=2))
        assert inp.source == "brep" and len(np.unique(inp.face_ids)) == n_faces
        area = (
            np.linalg.norm(np.cross(inp.triangles[:, 1] - inp.triangles[:, 0], inp.triangles[:, 2] - inp.triangles[:, 0]), axis=1).sum() / 2
        )
        assert area == pytest.approx(part.val().Area(), rel=2e-3)


def test_unreadable_part_file_is_one_error_line(tmp_path, capsys):
    bad = tmp_path / "bad.step"
    bad.write_text("ISO-10303-21;\nthis is not STEP\n")
    assert main(["run", str(bad), "--cell-size", "4", "--offset", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "bad.step" in err[0]


def test_closed_part_gets_its_layer_inside(tmp_path):
    box = cq.Workplane().box(30, 20, 12).edges("|Z").fillet(3)
    stl = _stl(box, tmp_path / "box.stl")
    tris = read_input(stl, Config(cell_size=4, offset=2)).triangles
    for side, inside in (("auto", True), ("out", False)):
        cfg = Config(cell_size=4, offset=2, side=side)
        res = mesh_stage(prepare(stl, cfg), cfg, {})
        rule = res.report["bodies"][0]["side_rule"]
        assert res.report["bodies"][0]["closed"] and ("inside" in rule) == inside
        w = _winding(tris, res.offsets.layers[-1])
        assert np.all(w > 0.5) if inside else np.all(w < 0.5), (side, w.min(), w.max())
        assert res.report["cells"]["non_positive_jacobians"] == 0


def test_plate_with_holes_smaller_than_the_layer_thins_and_never_folds(tmp_path):
    """Holes of 3 mm under a 2.5 mm layer: the exact offset folds round them, so the layer thins there."""
    stl = _stl(_plate(holes=3.0), tmp_path / "plate.stl")
    cfg = Config(cell_size=4, offset=2.5)
    res = mesh_stage(prepare(stl, cfg), cfg, {})
    th = res.report["offset"]["thinning"]
    assert th["thinned_elements"] > 0 and th["thickness_min"] < 2.5 and th["thickness_median"] == pytest.approx(2.5)
    assert res.report["cells"]["non_positive_jacobians"] == 0
    tris = read_input(stl, cfg).triangles
    assert np.all(_winding(tris, res.offsets.layers[-1]) > 0.5)  # every offset node inside the plate
    # Neighbouring nodes change thickness gradually: at most half a layer per layer of distance (plus one step).
    scale = res.offsets.scale
    q = res.mesh.quads
    e = np.concatenate([q[:, [0, 1]], q[:, [1, 2]], q[:, [2, 3]], q[:, [3, 0]]])
    gap = np.abs(scale[e[:, 0]] - scale[e[:, 1]])
    length = np.linalg.norm(res.mesh.points[e[:, 0]] - res.mesh.points[e[:, 1]], axis=1)
    assert np.all(gap <= 0.5 * length / 2.5 + 1e-9)


def test_wall_thinner_than_two_layers_stops_short_of_its_middle(tmp_path):
    """A 4 mm wall under 2.5 mm layers from both sides: each layer keeps clear of the wall's mid-plane."""
    wall = cq.Workplane().box(60, 40, 4)
    stl = _stl(wall, tmp_path / "wall.stl")
    cfg = Config(cell_size=4, offset=2.5)
    res = mesh_stage(prepare(stl, cfg), cfg, {})
    P, Q = res.mesh.points, res.offsets.layers[-1]
    top = np.isclose(P[:, 2], 2.0) & (np.abs(P[:, 0]) < 20) & (np.abs(P[:, 1]) < 10)
    bottom = np.isclose(P[:, 2], -2.0) & (np.abs(P[:, 0]) < 20) & (np.abs(P[:, 1]) < 10)
    assert top.any() and bottom.any()
    assert np.all(Q[top, 2] > 0.1) and np.all(Q[bottom, 2] < -0.1)  # neither side reaches the mid-plane
    assert np.all(np.abs(Q[top | bottom, 2]) < 2.0)  # but both are inside the wall
    assert res.report["cells"]["non_positive_jacobians"] == 0


def test_several_bodies_give_one_shell_each(tmp_path):
    a = trimesh.creation.box((10, 10, 10))
    b = trimesh.creation.icosphere(subdivisions=3, radius=6).apply_translation([25, 0, 0])
    speck = trimesh.creation.box((0.5, 0.5, 0.5)).apply_translation([0, 30, 0])  # smaller than one cell
    stl = write_binary_stl(tmp_path / "three.stl", np.concatenate([a.triangles, b.triangles, speck.triangles]))
    out = tmp_path / "o"
    argv = ["run", str(stl), "--cell-size", "2.5", "--offset", "1.2", "--cell", "bcc", "--stl-only", "--out", str(out), "-q"]
    assert main(argv) == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["bodies"]) == 2 and rep["input"]["repairs"]["dropped_fragments"] == 1
    assert all(b["closed"] for b in rep["bodies"])
    assert rep["stl"]["bodies"] == 2 and rep["stl"]["ok"]
    mesh = trimesh.load(out / "lattice.stl")
    assert len(mesh.split(only_watertight=True)) == 2
    # --bodies largest keeps the box alone.
    assert main([*argv[:-3], "--bodies", "largest", "--out", str(tmp_path / "o2"), "-q"]) == 0
    rep2 = json.loads((tmp_path / "o2" / "report.json").read_text())
    assert len(rep2["bodies"]) == 1 and rep2["bodies"][0]["area"] == pytest.approx(a.area, rel=1e-6)


def test_face_selectors(tmp_path):
    part = _plate()
    step = tmp_path / "plate.step"
    cq.exporters.export(part, str(step))
    top_area = part.faces(">Z").val().Area()
    cfg = Config(cell_size=4, offset=2, faces=">Z")
    p = prepare(step, cfg)
    assert len(p.bodies) == 1 and p.surface.area == pytest.approx(top_area, rel=2e-3)
    assert p.bodies[0].closed and "inside" in p.bodies[0].rule  # from a closed part: the layer goes under the top skin
    assert np.all(p.surface.normals[:, 2] < -0.999)  # wound towards the material
    stl = _stl(part, tmp_path / "plate.stl")
    q = prepare(stl, Config(cell_size=4, offset=2, faces="normal:0,0,1:30"))
    assert q.surface.area == pytest.approx(top_area, rel=2e-3)
    with pytest.raises(Exception, match="normal:X,Y,Z:DEG"):
        prepare(stl, Config(cell_size=4, offset=2, faces=">Z"))
    with pytest.raises(Exception, match="selects no face"):
        prepare(step, Config(cell_size=4, offset=2, faces="%SPHERE"))


def test_default_diameter_shrinks_with_a_warning_where_struts_would_touch(tmp_path, caplog):
    stl = _stl(_plate(), tmp_path / "plate.stl")
    out = tmp_path / "o"
    assert main(["run", stl, "--cell-size", "5", "--offset", "2.5", "--stl-only", "--out", str(out), "-q"]) == 0
    rep = json.loads((out / "report.json").read_text())
    d = rep["lattice"]["strut_diameter"]["nominal"]
    assert d <= 0.12 * 5 and d < rep["lattice"]["largest_sensible_diameter"]
    assert rep["stl"]["ok"]


def test_plugin_faces_of_a_solid_get_the_layer_under_their_skin():
    import cqcell.api  # noqa: F401  registers the plugin

    box = cq.Workplane().box(30, 20, 10)
    lat = box.faces(">Z").cqcellLattice(cell_size=4.0, offset=2.0, cell="bcc", strut_diameter=0.3, stl_only=True)
    nodes = lat.graph.nodes
    assert nodes[:, 2].max() <= 5.0 + 1e-9 and nodes[:, 2].min() == pytest.approx(3.0, abs=1e-6)  # between the top and 2 below it
    assert lat.report["bodies"][0]["closed"]


def test_iges_reader(tmp_path):
    from OCP.IGESControl import IGESControl_Writer

    part = cq.Workplane().box(20, 10, 5)
    path = tmp_path / "box.igs"
    w = IGESControl_Writer("MM", 1)
    w.AddShape(part.val().wrapped)
    w.ComputeModel()
    assert w.Write(str(path))
    inp = read_input(path, Config(cell_size=2, offset=1))
    assert inp.source == "brep" and len(np.unique(inp.face_ids)) == 6


def test_two_solids_in_a_step_give_two_valid_solids(tmp_path):
    a = cq.Workplane().box(8, 8, 8).val()
    b = cq.Workplane().center(20, 0).box(8, 8, 8).val()
    step = tmp_path / "two.step"
    cq.exporters.export(cq.Workplane().add(cq.Compound.makeCompound([a, b])), str(step))
    out = tmp_path / "o"
    argv = ["run", str(step), "--cell-size", "4", "--offset", "1.5", "--cell", "simple_cubic", "--strut-diameter", "0.4"]
    assert main([*argv, "--out", str(out), "-q"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["bodies"]) == 2 and rep["brep"]["step_reimport"]["solids"] == 2 and rep["brep"]["step_reimport"]["ok"]
    shape = cq.importers.importStep(str(out / "lattice.step"))
    solids = shape.solids().vals()
    assert len(solids) == 2 and all(s.isValid() for s in solids)
    # Each solid lies in its own box, give or take its node spheres (at most 3 strut radii): the layer went into the material.
    centres = sorted(round(s.Center().x) for s in solids)
    assert centres == [0, 20]
    for s in solids:
        bb = s.BoundingBox()
        assert max(bb.xlen, bb.ylen, bb.zlen) <= 8 + 2 * 3 * 0.2


@pytest.mark.parametrize("trim", [False, None], ids=["untrimmed", "trimmed by default"])
def test_stitched_mesh_merges_hubs_on_a_thinned_part_and_admesh_fixes_nothing(tmp_path, trim, monkeypatch):
    """Short struts in thinned cells overlap their neighbours' cut rings: those hubs merge, and nothing falls back.

    The stitched mesh has the volume of one batch union of the same pieces, cut by the same trim plan. The
    rounds that merge hubs build no clean node's hull twice.
    """
    import shutil

    from cqcell.mesh_out import stitch
    from cqcell.mesh_out.stl import check_mesh, clean_mesh, lattice_manifold, write_mesh
    from cqcell.pipeline import Stage, _trim_plan, hub_layout_of, run

    hulled: list[tuple] = []
    real_hulls = stitch.hull_faces
    monkeypatch.setattr(stitch, "hull_faces", lambda items, n: hulled.extend(tuple(c) for *_, c in items) or real_hulls(items, n))
    block = cq.Workplane().box(30, 20, 12).faces(">Z").workplane().hole(3)
    stl = _stl(block, tmp_path / "block.stl")
    res = run(stl, Config(cell_size=4, offset=2, stl_only=True, trim=trim, workers=1), None, until=Stage.LATTICE, figures=False)
    how = res.report["stl"]
    assert how["method"] == "stitched" and how["struts_merged_into_hubs"] > 0 and how["ok"], how
    assert len(hulled) >= how["clean_nodes"] and len(set(hulled)) == len(hulled)
    assert res.report["trim"]["on"] is (trim is None)  # a closed part is trimmed unless told not to be
    g = res.graph
    layout = hub_layout_of(res)
    plan = _trim_plan(res, layout)
    ref = clean_mesh(lattice_manifold(g.nodes, g.struts, g.radii_ends, layout.R, 24, plan), 1.0)
    assert abs(check_mesh(res.stl_mesh).volume / ref.volume - 1) < 5e-3
    if shutil.which("admesh") is None:
        pytest.skip("admesh is not installed (Debian package admesh; .ci/run installs it)")
    path = tmp_path / "l.stl"
    write_mesh(res.stl_mesh, path)
    fields = admesh_fields(path)
    for key in ("Edges fixed", "Facets removed", "Facets added", "Facets reversed", "Normals fixed", "Degenerate facets"):
        assert fields[key] == "0", (key, fields)


def test_a_few_crowded_cells_are_left_out_instead_of_shrinking_every_strut(caplog):
    """Fandisk at 1/20 of its diagonal: squeezed cells near its sharp edges bring struts within 1e-5 L."""
    from cqcell.pipeline import graph_stage
    from cqcell.truss.graph import struts_within
    from cqcell.truss.spacing import CROWDED_SHARE, clearance

    L = 0.123
    cfg = Config(cell_size=L, offset=L / 2)
    res = mesh_stage(prepare(str(DATA / "fandisk.ply"), cfg), cfg, {})
    n_before = res.mesh.n_elements
    caplog.set_level("WARNING")
    graph_stage(res)
    lat = res.report["lattice"]
    left = lat["elements_left_out_crowded"]
    assert 0 < left <= CROWDED_SHARE * n_before
    assert res.mesh.n_elements == n_before - left and len(res.cells.hexes) + len(res.cells.wedges) == res.mesh.n_elements
    d = lat["strut_diameter"]["nominal"]
    assert d >= 0.05 * L  # not the 4e-5 L that one crowded pair would have set
    g = res.graph
    within = struts_within(g.nodes, g.struts, L)
    assert within[1].min() > d and clearance(g.nodes, g.struts, within)[0] == pytest.approx(within[1].min())
    assert any("whose struts would come within" in r.getMessage() for r in caplog.records)


def test_the_mesh_chosen_sees_the_cells_its_layer_would_leave_out(tmp_path):
    """The filleted L-bracket at the real-parts settings: the best-scoring mesh folds 6 cells at its leg ends.

    The mesh stage weighs the cells, so it takes a mesh whose layer keeps every cell at full thickness.
    """
    bracket = cq.Workplane("XZ").polyline([(0, 0), (50, 0), (50, 5), (5, 5), (5, 40), (0, 40)]).close().extrude(30)
    bracket = bracket.edges("|Y").fillet(2).faces("<Z").workplane().pushPoints([(30, 15)]).hole(6)
    step = tmp_path / "bracket.step"
    cq.exporters.export(bracket, str(step))
    cfg = Config(cell_size=3.54, offset=1.77)
    res = mesh_stage(prepare(step, cfg), cfg, {})
    th = res.report["offset"]["thinning"]
    assert th["elements_left_out"] == 0 and th["thinned_elements"] == 0
    assert res.report["cells"]["non_positive_jacobians"] == 0


def test_best_mesh_weighs_left_out_and_thin_cells_and_checks_only_candidates_that_can_win():
    from cqcell.config import Mesher
    from cqcell.mesh.build import CellCheck, best_mesh, build_surface_mesh, mesh_score
    from cqcell.shapes import half_cylinder
    from cqcell.surface.load import surface_from_triangles

    s, _ = surface_from_triangles(half_cylinder())
    patches, grid = (build_surface_mesh(s, None, 0.085, 0.87, mesher=m) for m in (Mesher.PATCHES, Mesher.GRID))
    assert mesh_score(patches, 0.085) < mesh_score(grid, 0.085)
    asked = []

    def cells(bad_for):
        def check(mesh):
            asked.append(mesh)
            return CellCheck(mesh.n_elements // 10 if mesh is bad_for else 0, 1.0)

        return check

    assert best_mesh([grid, patches], 0.085) is patches
    assert best_mesh([grid, patches], 0.085, cells(grid)) is patches and asked == [patches]  # the grid cannot win: not checked
    asked.clear()
    assert best_mesh([grid, patches], 0.085, cells(patches)) is grid and asked == [patches, grid]
    thin = lambda mesh: CellCheck(0, 0.5 if mesh is patches else 1.0)  # noqa: E731  (half the nominal strut)
    assert best_mesh([grid, patches], 0.085, thin) is grid


def test_cells_whose_struts_meet_are_left_out_even_where_many_are_crowded(caplog):
    """A bracket with 3 mm gussets under a 3 mm layer: struts of neighbouring cells meet in 36 of its 294 cells.

    More than the share of crowded cells that may be left out to keep a diameter, so none were, and the run
    stopped with "struts of neighbouring cells meet". No diameter keeps struts apart that meet, so their cells
    always go; the diameter is then chosen from the rest.
    """
    from cqcell.pipeline import graph_stage
    from cqcell.truss.graph import struts_within
    from cqcell.truss.spacing import THINNEST, clearance

    bracket = cq.Workplane().box(70, 40, 6).translate((0, 0, 3)).union(cq.Workplane().box(6, 40, 50).translate((-32, 0, 25)))
    for y in (12, -12):
        rib = cq.Workplane("XZ").polyline([(-29, 6), (-29, 40), (10, 6)]).close().extrude(3).translate((0, 1.5 + y, 0))
        bracket = bracket.union(rib)
    cfg = Config(cell_size=6, offset=3)
    res = mesh_stage(prepare(bracket, cfg), cfg, {})
    caplog.set_level("WARNING")
    graph_stage(res)
    lat = res.report["lattice"]
    assert lat["elements_left_out_crowded"] > 0
    g = res.graph
    within = struts_within(g.nodes, g.struts, cfg.cell_size)
    spacing = clearance(g.nodes, g.struts, within)[0]
    d = lat["strut_diameter"]["nominal"]
    assert spacing > THINNEST * cfg.cell_size and d < spacing
    assert any("whose struts would come within" in r.getMessage() for r in caplog.records)


def test_a_b_rep_whose_hubs_would_unite_half_the_lattice_stops_with_what_to_change(tmp_path, capsys):
    """A 24 mm tube with a 2 mm wall at cell 5: its flat cells' struts overlap along their whole length.

    Merging the hubs whose middle discs those struts cover made one boolean of 154 of the 308 nodes, which
    OCCT had not finished after 35 minutes. The run stops before building it, with one error line that
    names --stl-only, and writes nothing; --stl-only then writes the lattice.
    """
    from cqcell.cad.fuse import MAX_HUB_NODES

    step = tmp_path / "tube.step"
    cq.exporters.export(cq.Workplane().circle(12).circle(10).extrude(20), str(step))
    out = tmp_path / "o"
    args = ["run", str(step), "--cell-size", "5", "--offset", "1.5", "--figures", "none", "--out", str(out)]
    assert main(args) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning:")]
    assert len(err) == 1 and err[0].startswith("error:") and "--stl-only" in err[0]
    united = int(err[0].split("would unite ")[1].split()[0])
    assert united > MAX_HUB_NODES
    assert not out.exists() and not list(tmp_path.glob(".o.cqcell-*"))
    assert main([*args, "--stl-only"]) == 0 and (out / "lattice.stl").exists()
