"""Templates, the lattice graph, diameters and density (thesis §3.9, §5.3.3)."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.cells import build_cells
from cqcell.errors import InputError, TemplateError
from cqcell.truss.diameter import assign_radii, cell_volume, diameter_for_density, expression, strut_volume
from cqcell.truss.graph import build_graph, check_graph
from cqcell.truss.templates import get_template, load_library, load_template

GOOD = """name = "mini"
description = "edges"
[hex]
nodes = [[0,0,0],[1,0,0],[1,1,0],[0,1,0],[0,0,1],[1,0,1],[1,1,1],[0,1,1]]
struts = [[0,1],[1,2],[2,3],[3,0],[4,5],[5,6],[6,7],[7,4],[0,4],[1,5],[2,6],[3,7]]
[prism]
nodes = [[0,0,0],[1,0,0],[0,1,0],[0,0,1],[1,0,1],[0,1,1]]
struts = [[0,1],[1,2],[2,0],[3,4],[4,5],[5,3],[0,3],[1,4],[2,5]]
"""


def test_library_has_every_named_cell_and_all_validate():
    lib = load_library()
    for name in (
        "thesis",
        "simple_cubic",
        "bcc",
        "bccz",
        "fcc",
        "fccz",
        "fbcc",
        "octet",
        "diamond",
        "kelvin",
        "iso_truss",
        "star",
        "face_diagonal",
        "octahedron",
    ):
        assert name in lib
    assert len(lib) >= 12


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace("[1,1,1],[0,1,1]]\nstruts", "[1,1,1],[0,1,1.5]]\nstruts"), "outside the unit cube"),
        (lambda t: t.replace("[3,7]]\n[prism]", "[3,7],[7,3]]\n[prism]"), "listed twice"),
        (lambda t: t.replace("[3,7]]\n[prism]", "[3,7],[2,2]]\n[prism]"), "zero length"),
        (lambda t: t.replace("[0,4],[1,5],[2,6],[3,7]]\n[prism]", "]\n[prism]").replace("[7,4],]", "[7,4]]"), "disconnected"),
        (lambda t: t.replace("[2,6],[3,7]]\n[prism]", "[2,6],[3,7],[0,5]]\n[prism]"), "differs from face y=0"),
        (lambda t: t.replace("[0,3],[1,4],[2,5]]", "[0,3],[1,4],[2,5],[0,4]]"), "does not carry the hex side-face pattern"),
        (lambda t: t.replace("struts = [[0,1],[1,2],[2,0]", "strut = [[0,1],[1,2],[2,0]"), "lacks 'struts'"),
    ],
)
def test_broken_templates_name_file_and_problem(tmp_path, edit, message):
    p = tmp_path / "mini.toml"
    p.write_text(edit(GOOD))
    with pytest.raises(TemplateError, match=message) as e:
        load_template(p)
    assert str(p) in str(e.value)


def test_user_folder_and_unknown_name(tmp_path):
    (tmp_path / "mini.toml").write_text(GOOD)
    assert get_template("mini", tmp_path).name == "mini"
    with pytest.raises(TemplateError, match="unknown cell 'nope'; choose one of: .*bcc"):
        get_template("nope")


def _block(n=2, L=1.0, with_tris=False):
    """An n x n block of unit cells on the plane z = 0, optionally with one quad split into triangles."""
    xs, ys = np.meshgrid(np.arange(n + 1) * L, np.arange(n + 1) * L, indexing="ij")
    pts = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
    idx = lambda i, j: i * (n + 1) + j
    quads = np.array([[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for i in range(n) for j in range(n)])
    tris = np.zeros((0, 3), int)
    if with_tris:
        q = quads[-1]
        quads = quads[:-1]
        tris = np.array([[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
    top = pts + [0, 0, L]
    cells = build_cells(pts, [top], quads, tris, np.zeros(len(quads), int), np.zeros(len(tris), int))
    return cells, quads, tris


def test_dedupe_counts_on_a_2x2_block():
    cells, q, t = _block(2)
    g = build_graph(cells, get_template("simple_cubic"), q, t, 1, 1.0)
    # A 2 x 2 x 1 block of cubes: 3 x 3 x 2 = 18 nodes; edges: 2 layers of 12 + 9 verticals = 33.
    assert len(g.nodes) == 18 and len(g.struts) == 33
    g = build_graph(cells, get_template("bcc"), q, t, 1, 1.0)
    assert len(g.nodes) == 18 + 4 and len(g.struts) == 4 * 8  # BCC struts are never shared
    g = build_graph(cells, get_template("fcc"), q, t, 1, 1.0)
    # Face centres: 4 tops + 4 bottoms + 12 sides, of which the 4 inner side faces are shared by two cells.
    assert len(g.nodes) == 18 + 4 + 4 + 8 + 4
    assert len(g.struts) == 4 * 24 - 4 * 4  # four shared side faces, four struts each


def test_hex_prism_continuity_on_a_mixed_mesh():
    for name in ("thesis", "fcc", "octet", "kelvin", "bccz"):
        cells, q, t = _block(2, with_tris=True)
        g = build_graph(cells, get_template(name), q, t, 1, 1.0)
        rep = check_graph(g, np.full(len(g.struts), 0.02))
        assert rep.components == 1, name
        assert rep.dangling_inside == 0, name
        assert rep.crossing_pairs == 0, name


def test_relative_density_of_simple_cubic_by_hand():
    cells, q, t = _block(1)
    g = build_graph(cells, get_template("simple_cubic"), q, t, 1, 1.0)
    assign_radii(g, None, 0.1, 1)
    assert cell_volume(cells) == pytest.approx(1.0)
    # 12 edges of length 1 and radius 0.05, overlaps not removed: 12 pi r^2.
    assert strut_volume(g) == pytest.approx(12 * np.pi * 0.05**2)
    d = diameter_for_density(g, 1.0, 12 * np.pi * 0.05**2)
    assert d == pytest.approx(0.1)


def test_graded_diameters():
    cells, q, t = _block(1)
    g = build_graph(cells, get_template("bcc"), q, t, 1, 1.0)
    assign_radii(g, "linear:0.1:0.3", 0.0, 1)
    ends = 2 * g.radii_ends
    h = g.height[g.struts]
    np.testing.assert_allclose(ends, 0.1 + 0.2 * h)
    assign_radii(g, "0.05 + 0.1*z", 0.0, 1)
    np.testing.assert_allclose(2 * g.radii_ends, 0.05 + 0.1 * g.nodes[g.struts][..., 2])
    for evil in ("__import__('os')", "x.__class__", "open('f')"):
        with pytest.raises(InputError, match="not allowed|unknown name|only these functions"):
            expression(evil)
    with pytest.raises(InputError, match="positive"):
        assign_radii(g, "z - 5", 0.0, 1)


def test_half_cylinder_graph_under_two_seconds(thesis):
    import time

    from cqcell.mesh.build import build_surface_mesh
    from cqcell.offset.layers import offset_layers
    from cqcell.shapes import half_cylinder
    from cqcell.surface.load import surface_from_triangles
    from cqcell.surface.sampling import sample

    s, _ = surface_from_triangles(half_cylinder())
    smp = sample(s, 0.025)
    m = build_surface_mesh(s, smp, 0.085, 0.87)
    off = offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], 0.08)
    cells = build_cells(m.points, off.layers, m.quads, m.tris, m.quad_partition, m.tri_partition)
    assert cells.count > 1000
    t0 = time.perf_counter()
    g = build_graph(cells, get_template("thesis"), m.quads, m.tris, 1, 0.085)
    assign_radii(g, None, 0.0102, 1)
    rep = check_graph(g)
    assert time.perf_counter() - t0 < 2.0
    assert rep.components == 1 and rep.dangling_inside == 0 and rep.crossing_pairs == 0
    assert rep.shortest_strut > 0.0102


def test_struts_too_fine_to_print_are_warned_with_a_fix_that_would_work():
    from cqcell.truss.spacing import too_fine_advice

    assert too_fine_advice(0.3, "mm") is None and too_fine_advice(0.01, "inch") is None  # 0.254 mm
    metres = too_fine_advice(0.003, "mm")  # a 0.06 m part read as millimetres
    assert "0.003 mm" in metres and "scale it" in metres and "--units inch" in metres  # 0.0762 mm in inches: printable
    assert "--units inch" not in too_fine_advice(0.0005, "mm")  # 0.0127 mm even in inches
    assert "--units inch" not in too_fine_advice(0.001, "inch")  # the flag already given is not suggested
