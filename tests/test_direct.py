"""The clean part of the lattice built face by face: known volumes, validity, and agreement with the boolean hubs."""

from __future__ import annotations

import numpy as np
import pytest
from OCP.TopAbs import TopAbs_SOLID

from cqcell.cad.fuse import fuse_lattice
from cqcell.cad.solids import count, is_valid, seam_clearance
from cqcell.truss.hubs import end_rings, hub_layout
from cqcell.truss.templates import load_library

from .test_cad import _graph


def _cap(R, t):
    """Volume of the spherical cap of a sphere of radius R beyond the plane at distance t from its centre."""
    h = R - t
    return np.pi * h * h * (3 * R - h) / 3


def _star(k: int, r_centre: float, r_leaf: float):
    """A node with ``k`` (3 or 6) axis-aligned struts of length 1, each to a leaf node."""
    axes = np.vstack([np.eye(3), -np.eye(3)])[:k]
    nodes = np.vstack([np.zeros(3), axes])
    struts = np.column_stack([np.zeros(k, int), np.arange(1, k + 1)])
    radii = np.tile([r_centre, r_leaf], (k, 1))
    return nodes, struts, radii


@pytest.mark.parametrize("r_leaf", [0.06, 0.09], ids=["cylinders", "cones"])
@pytest.mark.parametrize("k", [3, 6])
def test_star_has_the_exact_union_volume(k, r_leaf):
    # Union of spheres and struts: every sphere whole, plus each strut's
    # frustum between its two end circles, minus the two caps it covers.
    # With six struts no seam path runs between the centre's holes, so the
    # centre is a boolean hub glued to the leaves at the cut discs.
    nodes, struts, radii = _star(k, 0.06, r_leaf)
    res = fuse_lattice(nodes, struts, radii)
    if k == 3:
        assert res.direct_nodes == 4 and res.hubs == 0 and res.glue_mode == "none"
    else:
        assert res.direct_nodes == 6 and res.hubs == 1 and res.glue_mode == "full"
    assert count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)
    lay = hub_layout(nodes, struts, radii, True, 1.3)
    t, rho = end_rings(struts, radii, lay.R, lay.length)
    R0, R1 = lay.R[struts[:, 0]], lay.R[struts[:, 1]]
    h = lay.length - t[:, 0] - t[:, 1]
    frustum = np.pi / 3 * h * (rho[:, 0] ** 2 + rho[:, 0] * rho[:, 1] + rho[:, 1] ** 2)
    exact = 4 / 3 * np.pi * np.sum(lay.R**3) + np.sum(frustum - _cap(R0, t[:, 0]) - _cap(R1, t[:, 1]))
    assert res.volume == pytest.approx(exact, rel=1e-6)


@pytest.mark.parametrize("name", ["bcc", "thesis", "octet"])
def test_direct_and_boolean_hubs_give_the_same_solid(name):
    g = _graph(name, n=2)
    a = fuse_lattice(g.nodes, g.struts, g.radii_ends)
    b = fuse_lattice(g.nodes, g.struts, g.radii_ends, direct=False)
    assert a.direct_nodes > 0 and b.direct_nodes == 0
    for r in (a, b):
        assert count(r.shape, TopAbs_SOLID) == 1 and is_valid(r.shape)
    assert a.volume == pytest.approx(b.volume, rel=1e-5)


def test_seam_clearance_measures_pole_and_seam_distance():
    axis, seam = np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    d = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [np.cos(0.3), np.sin(0.3), 0]])
    got = seam_clearance(d, axis, seam)
    # On a pole, on the seam, a quarter turn away, on the far meridian (only the poles count), 0.3 rad off.
    assert got == pytest.approx([0, 0, np.pi / 2, np.pi / 2, 0.3])


def test_a_node_rejected_face_by_face_is_built_by_boolean(monkeypatch):
    import cqcell.cad.direct as direct

    real, calls = direct._sphere, []

    def reject_first(*args):
        calls.append(1)
        return None if len(calls) == 1 else real(*args)

    monkeypatch.setattr(direct, "_sphere", reject_first)
    g = _graph("bcc", n=2)
    a = fuse_lattice(g.nodes, g.struts, g.radii_ends)
    monkeypatch.setattr(direct, "_sphere", real)
    b = fuse_lattice(g.nodes, g.struts, g.radii_ends)
    assert a.direct_nodes == b.direct_nodes - 1 and a.hubs == b.hubs + 1
    assert count(a.shape, TopAbs_SOLID) == 1 and is_valid(a.shape)
    assert a.volume == pytest.approx(b.volume, rel=1e-6)


def test_progress_counts_nodes_and_hubs_up_to_the_total():
    g = _graph("thesis", n=2)
    calls: list[tuple[int, int]] = []
    res = fuse_lattice(g.nodes, g.struts, g.radii_ends, progress=lambda d, t: calls.append((d, t)))
    done = [d for d, _ in calls]
    assert done == sorted(done) and calls[-1][0] == calls[-1][1] == res.direct_nodes + res.hubs


def test_a_kernel_exception_in_the_face_by_face_build_falls_back_to_boolean_hubs(monkeypatch, caplog):
    import cqcell.cad.fuse as fuse

    def broken(*args, **kwargs):
        raise RuntimeError("kernel said no")

    monkeypatch.setattr(fuse, "direct_solids", broken)
    g = _graph("bcc", n=2)
    res = fuse_lattice(g.nodes, g.struts, g.radii_ends)
    assert res.direct_nodes == 0 and count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)
    assert "building every hub by boolean" in caplog.text and "kernel said no" in caplog.text


def _precise_volume(shape) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g, 1e-10, True, True)
    return g.Mass()


def _ellipse_edges(shape) -> list:
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAbs import GeomAbs_Ellipse
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    edges = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_EDGE, edges)  # each edge once, not once per face
    found = (TopoDS.Edge_s(edges.FindKey(i)) for i in range(1, edges.Extent() + 1))
    return [e for e in found if BRepAdaptor_Curve(e).GetType() == GeomAbs_Ellipse]


def _vee(deg: float, r: float = 0.04):
    """Two struts of length 1 leaving the origin ``deg`` degrees apart: they cross outside a 3 r sphere below 39 degrees."""
    th = np.radians(deg)
    nodes = np.array([[0, 0, 0], [1, 0, 0], [np.cos(th), np.sin(th), 0]], float)
    return nodes, np.array([[0, 1], [0, 2]]), np.full((2, 2), r)


@pytest.mark.parametrize("deg", [20, 31, 38])
def test_struts_crossing_outside_the_sphere_are_built_face_by_face_as_the_boolean_builds_them(deg):
    nodes, struts, radii = _vee(deg)
    a = fuse_lattice(nodes, struts, radii)
    b = fuse_lattice(nodes, struts, radii, crossings=False)
    assert (a.direct_nodes, a.hubs, a.glue_mode) == (3, 0, "none")
    assert b.hubs == 1
    for r in (a, b):
        assert count(r.shape, TopAbs_SOLID) == 1 and is_valid(r.shape)
    assert _precise_volume(a.shape) == pytest.approx(_precise_volume(b.shape), rel=1e-6)
    # The two strut faces share the half-ellipse, in two pieces that meet at its tip, in the bisector plane.
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    pieces = _ellipse_edges(a.shape)
    assert len(pieces) == 2
    w = np.array([1.0, 0, 0]) - nodes[2]
    for e in pieces:
        c = BRepAdaptor_Curve(e)
        for s in np.linspace(c.FirstParameter(), c.LastParameter(), 5):
            p = c.Value(s)
            assert abs(np.array([p.X(), p.Y(), p.Z()]) @ w) < 1e-9


def test_a_strut_crossed_at_both_ends_is_split_between_its_crossings():
    # The middle strut crosses a neighbour at each end, in planes turned 90 degrees apart,
    # so its two faces have their seams on different generators.
    th = np.radians(30)
    nodes = np.array([[0, 0, 0], [1, 0, 0], [np.cos(th), np.sin(th), 0], [1 - np.cos(th), 0, np.sin(th)]], float)
    struts = np.array([[0, 1], [0, 2], [1, 3]])
    radii = np.full((3, 2), 0.04)
    a = fuse_lattice(nodes, struts, radii)
    b = fuse_lattice(nodes, struts, radii, crossings=False)
    assert (a.direct_nodes, a.hubs) == (4, 0)
    assert count(a.shape, TopAbs_SOLID) == 1 and is_valid(a.shape)
    assert len(_ellipse_edges(a.shape)) == 4
    assert _precise_volume(a.shape) == pytest.approx(_precise_volume(b.shape), rel=1e-6)


def test_cones_that_cross_stay_boolean_hubs_unless_their_sphere_grows_to_part_them():
    nodes, struts, radii = _vee(31)
    radii = np.array([[0.04, 0.03], [0.04, 0.03]])
    r = fuse_lattice(nodes, struts, radii, layout=hub_layout(nodes, struts, radii, True, 1.3))  # spheres at their cap
    assert r.hubs == 1 and count(r.shape, TopAbs_SOLID) == 1 and is_valid(r.shape)
    grown = fuse_lattice(nodes, struts, radii)
    assert grown.hubs == 0 and count(grown.shape, TopAbs_SOLID) == 1 and is_valid(grown.shape)


def test_a_crossing_reads_back_from_step_as_the_same_solid(tmp_path):
    from cqcell.cad.export import write_step
    from cqcell.cad.step_check import check_step

    nodes, struts, radii = _vee(31)
    a = fuse_lattice(nodes, struts, radii)
    path = tmp_path / "vee.step"
    write_step(a.shape, path)
    got = check_step(path, a.volume)
    assert got["ok"] and got["solids"] == 1 and got["valid"]


# A diamond-cell node from the half cylinder (cell side 0.35): four struts at
# about 104 degrees on a sphere 1.4 times their radius. OCCT 7.9 returned no
# valid solid for it with the pole and seam between the holes.
_DIAMOND_HUB = (
    [([1.1580001972985, 0.9821428571428558, 0.43328629877151476], 0.02932731921035111)],
    [
        ([1.137310779166289, 0.9376193111276527, 0.3819082870620758], [1.153262884717039, 0.9719481791987382, 0.4215221350948844]),
        ([1.101269210031825, 1.0267857142857135, 0.4592419122077417], [1.1459670922885126, 0.991611971181374, 0.4387916960354229]),
        ([1.2171623654007724, 1.0268779318049832, 0.40169059577546673], [1.1699409541887396, 0.9911717799856389, 0.4269093078607044]),
        ([1.176794033234259, 0.9366326028474861, 0.49148620142204114], [1.1620116391260895, 0.9724289414585474, 0.44570875072076005]),
    ],
)


def test_a_hub_with_large_holes_fuses_with_a_pole_inside_a_hole():
    from cqcell.cad.fuse import build_hub

    spheres = [(np.array(c), r) for c, r in _DIAMOND_HUB[0]]
    stubs = [(np.array(m), np.array(e), 0.021, 0.021) for m, e in _DIAMOND_HUB[1]]
    hub = build_hub(spheres, stubs, 1.5e-7)
    assert count(hub, TopAbs_SOLID) == 1 and is_valid(hub)


def test_pole_on_strut_frames_put_a_pole_on_each_strut():
    from cqcell.cad.solids import pole_on_strut_frames

    d = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    frames = pole_on_strut_frames(d)
    assert len(frames) == 4
    for axis, seam in frames:
        assert np.isclose(abs(axis @ seam), 0, atol=1e-12)
        assert np.isclose(np.max(d @ axis), 1.0)  # the pole sits on one strut
        others = d[d @ axis < 0.999]
        # The far pole is 70.5 degrees from the other holes, and the seam runs between them.
        assert seam_clearance(others, axis, seam).min() > np.radians(50)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(load_library()))
def test_every_template_fuses_on_the_half_cylinder(name):
    # 400 to 2,000 struts per template: the diamond cell needed the pole-in-hole hubs.
    from cqcell.config import Config
    from cqcell.pipeline import graph_stage, mesh_stage, prepare
    from cqcell.shapes import half_cylinder

    L = 0.35
    cfg = Config(cell_size=L, offset=0.94 * L, angle_criterion=0.87, sample_length=0.025, strut_diameter=0.12 * L, cell=name)
    res = mesh_stage(prepare(half_cylinder(), cfg), cfg, {})
    graph_stage(res)
    g = res.graph
    r = fuse_lattice(g.nodes, g.struts, g.radii_ends)
    assert r.direct_nodes > 0 and count(r.shape, TopAbs_SOLID) == 1 and is_valid(r.shape, parallel=True)
