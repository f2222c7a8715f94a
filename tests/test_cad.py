"""B-rep, STEP round trip, watertight STL, admesh, slicer and CQ-editor script."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from OCP.TopAbs import TopAbs_SOLID

from cqcell.cad.export import write_step
from cqcell.cad.fuse import fuse_lattice
from cqcell.cad.solids import count, is_valid, volume
from cqcell.cad.step_check import check_step
from cqcell.engine import Engine
from cqcell.mesh_out.stl import check_mesh, clean_mesh, lattice_manifold, lattice_mesh, write_mesh
from cqcell.truss.diameter import assign_radii
from cqcell.truss.graph import build_graph
from cqcell.truss.layout import lattice_layout
from cqcell.truss.templates import get_template, load_library

from .conftest import admesh_fields
from .test_lattice import _block

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _graph(name, n=1, d=0.08):
    cells, q, t = _block(n, with_tris=n > 1)
    g = build_graph(cells, get_template(name), q, t, 1, 1.0)
    assign_radii(g, None, d, 1)
    return g


@pytest.mark.parametrize("name", sorted(load_library()))
def test_single_cell_of_every_template_fuses_to_one_valid_solid(name):
    g = _graph(name)
    res = fuse_lattice(g.nodes, g.struts, g.radii_ends)
    from OCP.TopAbs import TopAbs_SOLID

    from cqcell.cad.solids import count, is_valid

    assert count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)
    # Positive, and near the analytic estimate (struts overlap at nodes; spheres add a little).
    est = float(np.sum(np.pi * g.radii**2 * g.lengths))
    assert 0.6 * est < res.volume < 1.6 * est


def test_step_round_trip_and_stl_checks(tmp_path):
    g = _graph("thesis", n=2)
    with Engine(workers=2) as engine:
        res = fuse_lattice(g.nodes, g.struts, g.radii_ends, engine=engine)
    step = tmp_path / "l.step"
    write_step(res.shape, step, "mm")
    assert "SI_UNIT(.MILLI.,.METRE.)" in step.read_text(errors="ignore")
    chk = check_step(step, res.volume)
    assert chk["ok"], chk
    mesh, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, lattice_layout(g.nodes, g.struts, g.radii_ends, True, 1.3), True)
    assert how["method"] == "stitched"
    c = check_mesh(mesh)
    assert c.ok and c.open_edges == 0 and c.overused_edges == 0 and c.bodies == 1
    e = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert set(counts.tolist()) == {2}
    assert abs(c.volume / res.volume - 1) < 0.02
    stl = tmp_path / "l.stl"
    write_mesh(mesh, stl)
    if shutil.which("admesh") is None:
        pytest.skip("admesh is not installed (Debian package admesh; .ci/run installs it)")
    fields = admesh_fields(stl)
    for key in (
        "Edges fixed",
        "Facets removed",
        "Facets added",
        "Facets reversed",
        "Backwards edges",
        "Normals fixed",
        "Degenerate facets",
    ):
        assert fields[key] == "0", (key, fields)
    assert fields["Number of parts"] == "1"


@pytest.mark.parametrize("name", sorted(load_library()))
@pytest.mark.parametrize("with_nodes", [True, False])
def test_stitched_mesh_matches_one_batch_union(name, with_nodes):
    """Node-by-node stitching gives a closed, one-body mesh of the batch union's volume, for every cell."""
    g = _graph(name, n=2)
    lay = lattice_layout(g.nodes, g.struts, g.radii_ends, with_nodes, 1.3)
    mesh, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, lay, with_nodes)
    if with_nodes:
        assert how["method"] == "stitched", how
    c = check_mesh(mesh)
    assert c.ok and c.open_edges == 0 and c.overused_edges == 0, c
    ref = clean_mesh(lattice_manifold(g.nodes, g.struts, g.radii_ends, lay.R if with_nodes else None, 24), 1.0)
    # Both polygonise the same solids; node spheres are sampled differently (hull of Fibonacci points).
    assert abs(c.volume / ref.volume - 1) < 5e-3


@pytest.mark.parametrize("suffix", ["stl", "3mf"])
def test_prusa_slicer_slices_the_mesh(tmp_path, suffix):
    if shutil.which("prusa-slicer") is None:
        pytest.skip("prusa-slicer is not installed (Debian package prusa-slicer; .ci/run installs it)")
    g = _graph("bcc", n=2, d=0.15)
    g.nodes *= 10.0  # 10 mm cells
    g.radii_ends *= 10.0
    mesh, _ = lattice_mesh(g.nodes, g.struts, g.radii_ends, lattice_layout(g.nodes, g.struts, g.radii_ends, True, 1.3), True)
    path = tmp_path / f"l.{suffix}"
    write_mesh(mesh, path)
    gcode = tmp_path / "l.gcode"
    run = subprocess.run(["prusa-slicer", "--export-gcode", str(path), "--output", str(gcode)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    assert gcode.stat().st_size > 10_000 and "G1" in gcode.read_text()[:200000]


def test_cq_editor_script_runs_headless_through_cqgi():
    import cadquery.cqgi as cqgi

    src = (ROOT / "examples" / "cq_editor_lattice.py").read_text()
    result = cqgi.parse(src).build()
    assert result.success, result.exception
    shown = result.results[0].shape  # the example shows the light preview; the solid is one attribute away
    solid = shown.solid
    assert solid.isValid() and solid.Volume() > 0 and len(solid.Solids()) == 1
    assert shown.mesh.triangles > 0 and len(shown.vals()) == 1


def test_api_returns_workplane_with_assembly():
    import cadquery as cq

    import cqcell
    from cqcell.shapes import half_cylinder

    res = cqcell.lattice(half_cylinder(radius=1, height=0.8), cell_size=0.4, offset=0.3, cell="bcc", strut_diameter=0.05)
    assert isinstance(res, cq.Workplane)
    assert res.val().isValid() and len(res.solids().vals()) == 1
    assert isinstance(res.assembly, cq.Assembly) and "layer_0" in [c.name for c in res.assembly.children]
    assert res.graph is not None and res.surface_mesh is not None and res.stl_mesh is not None


def _fem_stiffness(tmp_path, cell, layers, d, support):
    import json

    from cqcell.cli import main

    from .conftest import grid_tris, write_binary_stl

    stl = write_binary_stl(tmp_path / "p.stl", grid_tris(3, 3, size=10.0))
    out = tmp_path / f"{cell}-{support}-d{d}"
    argv = ["run", stl, "--cell-size", 10, "--offset", 10, "--layers", layers, "--cell", cell, "--strut-diameter", d]
    argv += ["--stl-only", "--fem", "--solve", "--fem-support", support, "--out", out, "-q"]
    assert main([str(a) for a in argv]) == 0
    fem = json.loads((out / "fem.json").read_text())
    assert fem["stiffness"] > 0 and fem["max_von_mises"] > 0 and fem["support"] == support
    assert (out / "lattice_beams.inp").exists() and (out / "cells.inp").exists()
    return fem["stiffness"]


@pytest.mark.parametrize(
    "cell, layers, support, lo, hi",
    [
        ("simple_cubic", 1, "clamped", 3.8, 4.2),
        ("bccz", 1, "sliding", 3.6, 5.0),
        ("diamond", 1, "sliding", 9.0, 16.5),
        ("kelvin", 2, "clamped", 4.5, 17.0),
    ],
)
def test_calculix_stiffness_scales_with_diameter(tmp_path, cell, layers, support, lo, hi):
    """Doubling d multiplies the layer's stiffness by 4 when struts stretch and by up to 16 when they bend.

    The struts are slender (d/L = 0.04 and 0.08), so a stretch-dominated cell follows EA ~ d^2 and a
    bending-dominated one EI ~ d^4, less the small axial share that grows as (d/L)^2.

    * simple cubic, clamped: the normal struts carry the load axially; 4 within 5 % (beam shear and
      the mid-node mesh).
    * BCCZ on sliding platens: the z struts stretch; the diagonals add a little bending: 4 +25/-10 %.
    * diamond on sliding platens, the textbook bending-dominated cell (connectivity 4): measured 10.5
      (d^3.4); we require at least 9 (d^3.2), allowing for the axial share and beam shear.
    * Kelvin in a clamped 2-layer panel: the clamped faces carry much of the load axially, so it lies
      between stretching and bending (measured 5.6); we require more than stretching.
    """
    if shutil.which("ccx") is None:
        pytest.skip("CalculiX ccx is not installed (Debian package calculix-ccx; .ci/run installs it)")
    k = [_fem_stiffness(tmp_path, cell, layers, d, support) for d in (0.4, 0.8)]
    assert lo <= k[1] / k[0] <= hi, k[1] / k[0]


def test_target_density_is_met_by_the_measured_mesh(tmp_path):
    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.shapes import two_planes

    cfg = Config(cell_size=0.5, offset=0.4, angle_criterion=1.0, sample_length=0.1, cell="bcc", target_density=0.08, stl_only=True)
    res = run(two_planes(), cfg, None)
    lat = res.report["lattice"]
    assert lat["relative_density_measured"] == pytest.approx(0.08, rel=0.01)


def test_nodes_none_still_fuses_one_solid():
    g = _graph("bcc", n=1, d=0.1)
    res = fuse_lattice(g.nodes, g.struts, g.radii_ends, with_nodes=False)
    from OCP.TopAbs import TopAbs_SOLID

    from cqcell.cad.solids import count, is_valid

    assert count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)


def test_mesh_check_agrees_with_trimesh_and_catches_defects():
    """Our linear-time check against trimesh's own, on a good mesh and on three broken copies of it."""
    import trimesh

    good = trimesh.creation.icosphere(2)
    two = trimesh.util.concatenate([good, good.copy().apply_translation([3.0, 0, 0])])
    holed = trimesh.Trimesh(good.vertices, good.faces[1:], process=False)
    flipped_faces = good.faces.copy()
    flipped_faces[0] = flipped_faces[0, ::-1]
    flipped = trimesh.Trimesh(good.vertices, flipped_faces, process=False)
    for mesh, ok, bodies in ((good, True, 1), (two, False, 2), (holed, False, 1), (flipped, False, 1)):
        c = check_mesh(mesh)
        assert c.ok is ok and c.bodies == bodies
        assert c.watertight == mesh.is_watertight
        assert c.winding_consistent == mesh.is_winding_consistent
        if mesh.is_watertight and mesh.is_winding_consistent:
            assert abs(c.volume - mesh.volume) < 1e-9
    assert check_mesh(holed).open_edges == 3


@pytest.mark.parametrize("units, unit_name", [("mm", "millimeter"), ("inch", "inch")])
def test_3mf_reads_back_with_units_and_the_same_solid(tmp_path, units, unit_name):
    import trimesh

    g = _graph("bcc", n=2)
    mesh, how = lattice_mesh(g.nodes, g.struts, g.radii_ends, lattice_layout(g.nodes, g.struts, g.radii_ends, True, 1.3), True)
    path = tmp_path / "l.3mf"
    write_mesh(mesh, path, units, how["check"])
    back = trimesh.load(path, force="mesh")
    assert back.units == unit_name
    assert len(back.faces) == len(mesh.faces) and back.is_watertight
    assert abs(back.volume / how["check"].volume - 1) < 1e-6


def test_flip_caps_removes_flat_triangles_and_keeps_the_mesh_closed():
    """A vertex pushed onto the edge between its neighbours makes cap triangles (a corner of ~180 degrees)."""
    import trimesh

    from cqcell.mesh_out.stl import flip_caps

    sphere = trimesh.creation.icosphere(2)
    v, f = np.array(sphere.vertices), np.array(sphere.faces)
    # Vertex 0's neighbours p, q across one face: put vertex 0 almost on the segment p-q.
    tri = f[np.flatnonzero((f == 0).any(axis=1))[0]]
    p, q = [x for x in tri if x != 0]
    v[0] = 0.5 * (v[p] + v[q]) + 1e-9 * (v[0] - 0.5 * (v[p] + v[q]))

    def max_corner(faces):
        t = v[faces]
        e = [t[:, (k + 1) % 3] - t[:, k] for k in range(3)]
        g = [t[:, (k + 2) % 3] - t[:, k] for k in range(3)]
        cos = np.stack([(e[k] * g[k]).sum(1) / np.linalg.norm(e[k], axis=1) / np.linalg.norm(g[k], axis=1) for k in range(3)], 1)
        return np.degrees(np.arccos(np.clip(cos.min(), -1, 1)))

    assert max_corner(f) > 179.0
    f2, flipped = flip_caps(v, f)
    assert flipped >= 1 and max_corner(f2) < 179.0
    c = check_mesh(trimesh.Trimesh(v, f2, process=False))
    assert c.watertight and c.winding_consistent and c.bodies == 1


@pytest.mark.parametrize("name", ["seam_hub", "plate_hub", "plate_hub_2"])
def test_a_hub_whose_sphere_seam_runs_through_holes_reads_back_from_step(tmp_path, name):
    """Merged hubs from real parts: with default frames the STEP reader rebuilt a sphere face wrongly.

    ``seam_hub`` (two-body export) reads back open. The plate's hubs (8 and 7
    spheres) read back with a sphere face larger than written under every
    strut-based frame while the STEP carried parameter curves. Seams run
    through material in one piece save them all.
    """
    import json

    from cqcell.cad.export import read_step, write_step
    from cqcell.cad.fuse import _fused_hub, _hub_parts, build_hub
    from cqcell.cad.seams import reads_back, seam_broken

    from .conftest import DATA

    spec = json.loads((DATA / f"{name}.json").read_text())
    spheres = [(np.array(c), r) for c, r in spec["spheres"]]
    stubs = [(np.array(m), np.array(e), a, b) for m, e, a, b in spec["stubs"]]
    plain = _fused_hub(_hub_parts(spheres, stubs, -1), 0.0)
    assert plain is not None and is_valid(plain) and seam_broken(plain)
    if name == "seam_hub":
        # Still open on re-import; the plate's two read back since STEP files leave out the parameter curves.
        assert not reads_back(plain)
    hub = build_hub(spheres, stubs, 1e-6)
    write_step(hub, tmp_path / "hub.step")
    back = read_step(tmp_path / "hub.step")
    assert count(back, TopAbs_SOLID) == 1 and is_valid(back)
    assert volume(back) == pytest.approx(volume(plain), rel=1e-5)
    assert reads_back(hub)
    if name == "seam_hub":
        assert not seam_broken(hub)  # rebuilt with its seams through material


def test_voids_the_lattice_encloses_are_filled_in_the_stl_and_the_step():
    """A hollow box (a shell wound inwards inside the outer one) loses its void in both outputs; nothing else changes."""
    import cadquery as cq
    import trimesh

    from cqcell.cad.solids import without_cavities
    from cqcell.mesh_out.stl import without_cavity_shells

    outer = trimesh.creation.box((4.0, 4.0, 4.0))
    inner = trimesh.creation.box((1.0, 2.0, 1.0))
    inner.invert()
    hollow = trimesh.util.concatenate([outer, inner])
    c = check_mesh(hollow)
    assert c.watertight and c.bodies == 1 and c.cavities == 1 and c.volume == pytest.approx(64.0 - 2.0)
    filled, largest, voids = without_cavity_shells(hollow)
    c = check_mesh(filled)
    assert c.ok and c.cavities == 0 and c.volume == pytest.approx(64.0) and largest == pytest.approx(2.0) and voids == 1
    # Below a volume: a void of 2 stays when only voids under 1.5 go, and goes under 2.5.
    kept, _, voids = without_cavity_shells(hollow, max_volume=1.5)
    assert voids == 0 and check_mesh(kept).cavities == 1
    _, _, voids = without_cavity_shells(hollow, max_volume=2.5)
    assert voids == 1
    # Two voids: both go, and the larger one's extent is reported.
    tall = trimesh.creation.box((0.5, 0.5, 3.0))
    tall.apply_translation([1.2, 1.2, 0.0])
    tall.invert()
    filled, largest, voids = without_cavity_shells(trimesh.util.concatenate([outer, inner, tall]))
    assert voids == 2 and largest == pytest.approx(3.0) and check_mesh(filled).volume == pytest.approx(64.0)
    # Two bodies, one hollow: only the void goes.
    other = trimesh.creation.box((1.0, 1.0, 1.0))
    other.apply_translation([10.0, 0, 0])
    filled, _, _ = without_cavity_shells(trimesh.util.concatenate([hollow, other]))
    c = check_mesh(filled, 2)
    assert c.ok and c.bodies == 2 and c.volume == pytest.approx(65.0)

    solid = cq.Workplane().box(4, 4, 4).cut(cq.Workplane().box(1, 2, 1)).val().wrapped
    assert volume(solid) == pytest.approx(62.0)
    out, n = without_cavities(solid)
    assert n == 1 and is_valid(out) and count(out, TopAbs_SOLID) == 1 and volume(out) == pytest.approx(64.0)
    same, n = without_cavities(cq.Workplane().box(4, 4, 4).val().wrapped)
    assert n == 0 and volume(same) == pytest.approx(64.0)


# A node of the diamond cell on an STL half cylinder, beside a strut's free end: OCCT's one-shot fuse of its sphere
# and four half-struts returned one valid solid without the second half-strut, so the free end's hub was left apart.
_LOST_HUB_CENTRE = np.array([-0.8839781145085357, 2.4107142857142856, 0.6037232258696521])
_LOST_HUB_STUBS = [  # middle of the free length, then the end ring's centre on the sphere
    ([-0.8958402944871255, 2.3615933671940437, 0.6746713686367412], [-0.8861409230069893, 2.4017581629595157, 0.6166590645100298]),
    ([-0.822446121651671, 2.4602235496040743, 0.6207298785361851], [-0.8718818043772699, 2.420447099208148, 0.6070664906559502]),
    ([-0.948385504533634, 2.4600025339358638, 0.5808991047716973], [-0.8961188387510052, 2.420005067871727, 0.5994209034153651]),
    ([-0.8689072049047711, 2.3613663210610794, 0.538347676012386], [-0.881104226984996, 2.4013040706935875, 0.5912566938540653]),
]


def test_a_hub_keeps_every_half_strut_and_joins_its_neighbours():
    from cqcell.cad.fuse import build_hub, fuse_shapes
    from cqcell.cad.solids import strut_solid

    r = 0.021
    stubs = [(np.array(m), np.array(e), r, r) for m, e in _LOST_HUB_STUBS]
    hub = build_hub([(_LOST_HUB_CENTRE, 0.02905634852541219)], stubs, 1e-7)
    assert count(hub, TopAbs_SOLID) == 1 and is_valid(hub)
    for m, e, _, _ in stubs:
        # Each half-strut's other half, from the same middle disc outwards, joins the hub into one solid.
        other = strut_solid(m, m + 2.0 * (m - e), r, r)
        joined = fuse_shapes([hub, other])
        assert count(joined, TopAbs_SOLID) == 1, m
        assert abs(volume(joined) - volume(hub) - volume(other)) < 1e-3 * volume(other)


def test_the_ring_check_finds_a_half_strut_missing_from_a_hub():
    from cqcell.cad.fuse import _hub_parts, _keeps_rings, _rings, fuse_shapes

    r = 0.021
    stubs = [(np.array(m), np.array(e), r, r) for m, e in _LOST_HUB_STUBS]
    spheres = [(_LOST_HUB_CENTRE, 0.02905634852541219)]
    parts = _hub_parts(spheres, stubs, 0)  # the sphere, then one part per half-strut
    assert len(_rings(spheres, stubs)) == len(stubs) and _keeps_rings(fuse_shapes(parts), _rings(spheres, stubs))
    for k in range(len(stubs)):
        without = fuse_shapes(parts[: 1 + k] + parts[2 + k :])
        assert count(without, TopAbs_SOLID) == 1 and is_valid(without)  # sound in itself: only the rings tell
        assert not _keeps_rings(without, _rings(spheres, stubs)), k
        assert _keeps_rings(without, _rings(spheres, stubs[:k] + stubs[k + 1 :])), k


def test_a_strut_with_free_ends_reads_back_from_step(tmp_path):
    # A free end's sphere had the strut's own radius, which meets the strut tangentially along its equator; built as
    # a boolean hub, it did not read back from STEP without parameter curves.
    from cqcell.cad.seams import reads_back
    from cqcell.truss.nodes import node_radii

    nodes = np.array([[0.0, 0.0, 0.0], [1.0, 0.3, 0.2], [2.0, 0.0, 0.1]])
    struts = np.array([[0, 1], [1, 2]])
    radii = np.full((2, 2), 0.05)
    R = node_radii(nodes, struts, radii, 1.0)
    assert R[0] == R[2] > 1.01 * 0.05
    res = fuse_lattice(nodes, struts, radii, direct=False)
    assert count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)
    assert reads_back(res.shape, pcurves=(False,))
    step = tmp_path / "free.step"
    write_step(res.shape, step, "mm")
    chk = check_step(step, res.volume)
    assert chk["ok"], chk


# A diamond-cell node on the STL half cylinder: four holes of 46 degrees on a sphere 1.38 times the strut radius.
_BIG_HOLES_CENTRE = np.array([-0.8839781145085359, 1.696428571428572, 0.6037232258696522])
_BIG_HOLES_STUBS = [
    ([-0.822446121651671, 1.7459378353183603, 0.6207298785361852], [-0.87188180437727, 1.7061613849224349, 0.6070664906559503]),
    ([-0.8958402944871258, 1.6473076529083301, 0.6746713686367412], [-0.8861409230069895, 1.6874724486738022, 0.61665906451003]),
    ([-0.9483855045336342, 1.7457168196501498, 0.5808991047716974], [-0.8961188387510054, 1.7057193535860136, 0.5994209034153652]),
    ([-0.8689072049047712, 1.6470806067753658, 0.538347676012386], [-0.8811042269849961, 1.687018356407874, 0.5912566938540653]),
]


def test_a_hub_whose_holes_no_frame_keeps_off_the_poles_reads_back_from_step(tmp_path):
    # With its poles between the holes, a hole edge passed 2.4 degrees from a pole and the STEP reader rebuilt that
    # sphere face 0.3 % smaller (the solid's volume 2.7e-4 off); with a pole inside a hole it reads back as written.
    from cqcell.cad.fuse import build_hub

    stubs = [(np.array(m), np.array(e), 0.021, 0.021) for m, e in _BIG_HOLES_STUBS]
    hub = build_hub([(_BIG_HOLES_CENTRE, 0.029056348525412216)], stubs, 1e-7)
    assert count(hub, TopAbs_SOLID) == 1 and is_valid(hub)
    step = tmp_path / "hub.step"
    write_step(hub, step, "mm")
    chk = check_step(step, volume(hub))
    assert chk["ok"], chk
