"""The STEP re-import check, face by face and in parts."""

from __future__ import annotations

import json

import numpy as np
import pytest
from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

from cqcell.cad.export import write_step
from cqcell.cad.fuse import _fused_hub, _hub_parts, _middle_discs, build_hub
from cqcell.cad.solids import volume
from cqcell.cad.step_check import check_part, check_step, combine, face_count

from .conftest import DATA


def _holed_block(x0: float = 0.0):
    """A 40 x 30 x 8 block with a 6 mm hole through it, its corner at (x0, 0, 0)."""
    box = BRepPrimAPI_MakeBox(gp_Pnt(x0, 0, 0), 40.0, 30.0, 8.0).Shape()
    hole = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x0 + 20, 15, -1), gp_Dir(0, 0, 1)), 3.0, 10.0).Shape()
    return BRepAlgoAPI_Cut(box, hole).Shape()


@pytest.mark.parametrize("x0", [0.0, 5000.0])
def test_a_holed_block_reads_back_with_its_known_volume_far_from_the_origin_too(tmp_path, x0):
    shape = _holed_block(x0)
    exact = 40 * 30 * 8 - np.pi * 9 * 8
    write_step(shape, tmp_path / "b.step")
    got = check_step(tmp_path / "b.step", exact, expected_faces=face_count(shape))
    assert got["ok"] and got["solids"] == 1 and got["faces"] == 7 and got["valid"]
    assert got["volume"] == pytest.approx(exact, rel=1e-7)


def test_a_wrong_volume_solid_count_or_face_count_fails(tmp_path):
    shape = _holed_block()
    exact = volume(shape)
    write_step(shape, tmp_path / "b.step")
    assert check_step(tmp_path / "b.step", exact)["ok"]
    assert not check_step(tmp_path / "b.step", exact * 1.001)["ok"]
    assert not check_step(tmp_path / "b.step", exact, expected_solids=2)["ok"]
    assert not check_step(tmp_path / "b.step", exact, expected_faces=8)["ok"]


def test_parts_add_up_to_the_whole_check(tmp_path):
    shape = _holed_block()
    write_step(shape, tmp_path / "b.step")
    whole = check_part(tmp_path / "b.step")
    parts = [check_part(tmp_path / "b.step", i, 3) for i in range(3)]
    assert sum(p["faces"] for p in parts) == whole["faces"] == 7
    assert sum(p["volume"] for p in parts) == pytest.approx(whole["volume"], rel=1e-12)
    assert combine(parts, volume(shape), 1, 7)["ok"]


@pytest.mark.parametrize("name", ["seam_hub", "plate_hub", "plate_hub_2"])
def test_hubs_the_full_reader_rebuilds_wrongly_fail_and_their_mended_build_passes(tmp_path, name):
    """Merged hubs from real parts whose sphere seams holes cut (see test_cad's test of them).

    ``seam_hub`` reads back open from either file; the plate's hubs read back
    with a sphere face larger than written from the file with parameter
    curves. The face-by-face check must fail where the whole reader does, and
    pass the hub built with its seams through material.
    """
    spec = json.loads((DATA / f"{name}.json").read_text())
    spheres = [(np.array(c), r) for c, r in spec["spheres"]]
    stubs = [(np.array(m), np.array(e), a, b) for m, e, a, b in spec["stubs"]]
    plain = _fused_hub(_hub_parts(spheres, stubs, -1), 0.0)
    write_step(plain, tmp_path / "plain.step", pcurves=True)
    assert not check_step(tmp_path / "plain.step", volume(plain))["ok"]
    hub = build_hub(spheres, stubs, 1e-6)
    for pcurves in (False, True):
        write_step(hub, tmp_path / "hub.step", pcurves=pcurves)
        assert check_step(tmp_path / "hub.step", volume(hub), expected_faces=face_count(hub))["ok"]


def _struts_frame(c, r, cuts, dirs):
    from cqcell.cad.solids import sphere_frame

    return sphere_frame(dirs)


def _removed_cap_frame(c, r, cuts, dirs):
    return np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])  # a pole in the top cut's cap, the other where two circles cross


@pytest.mark.parametrize(
    "name, solids, bad_frame",
    [("plate_trim_hub", 2, _struts_frame), ("corner_trim_hub", 1, _removed_cap_frame)],
)
def test_trimmed_hubs_read_back_with_their_poles_away_from_every_cut_circle(tmp_path, name, solids, bad_frame):
    """Trimmed hubs of real parts, each sphere cut by planes through or near its centre.

    ``plate_trim_hub``: where the plate's two layers meet in the middle of its
    wall, two solids; with frames from the struts alone a pole lies 8.5
    degrees from a cut circle and a face reads back with a wire turned over.
    ``corner_trim_hub``: a node at a filleted corner of the two-body export,
    cut by three planes through its centre; with one pole in the top cut's
    cap, the other lies where the two side circles cross, and the face
    reads back open. Both must fail the check with those frames and pass it
    as built.
    """
    from OCP.TopAbs import TopAbs_SOLID

    from cqcell.cad.solids import count, node_solid, strut_solid, trimmed

    spec = json.loads((DATA / f"{name}.json").read_text())
    spheres = [(np.array(c), r, None, [np.array(k) for k in cuts]) for c, r, cuts in spec["spheres"]]
    stubs = [(np.array(m), np.array(e), a, b, [np.array(k) for k in cuts]) for m, e, a, b, cuts in spec["stubs"]]
    hub = build_hub(spheres, stubs, 1e-6)
    assert count(hub, TopAbs_SOLID) == solids
    for pcurves in (False, True):
        write_step(hub, tmp_path / "hub.step", pcurves=pcurves)
        assert check_step(tmp_path / "hub.step", volume(hub), expected_solids=solids, expected_faces=face_count(hub))["ok"]
    parts = []
    for c, r, _, cuts in spheres:
        dirs = np.array([m - c for m, *_ in stubs])
        parts.append(trimmed(node_solid(c, r, bad_frame(c, r, cuts, dirs / np.linalg.norm(dirs, axis=1)[:, None])), cuts, c, 2 * r))
    for m, e, a, b, cuts in stubs:
        piece = strut_solid(m, e, a, b)
        parts.append(trimmed(piece, cuts, 0.5 * (m + e), np.linalg.norm(e - m) + 2 * max(a, b)) if cuts else piece)
    plain = _fused_hub(parts, 0.0, _middle_discs(spheres, stubs))
    assert plain is not None
    write_step(plain, tmp_path / "plain.step")
    assert not check_step(tmp_path / "plain.step", volume(plain), expected_solids=solids)["ok"]


def test_face_volume_integrals_add_up_to_a_fused_lattices_volume():
    """Over each edge's whole parameter range at once, the faces of this small lattice summed to 0.340 against 0.411."""
    from OCP.gp import gp_Pnt
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopoDS import TopoDS

    from cqcell.cad.fuse import fuse_lattice
    from cqcell.cad.solids import subshapes
    from cqcell.cad.step_check import _face_volume

    from .test_cad import _graph

    g = _graph("thesis", n=2)
    lattice = fuse_lattice(g.nodes, g.struts, g.radii_ends).shape
    about = gp_Pnt(*g.nodes.mean(axis=0))
    total = sum(_face_volume(TopoDS.Face_s(f), about) for f in subshapes(lattice, TopAbs_FACE))
    assert total == pytest.approx(volume(lattice), rel=1e-6)


def test_a_merged_trimmed_hub_keeps_its_poles_off_its_neighbour_spheres_circles(tmp_path, monkeypatch):
    """``merged_trim_hub``: three spheres of the two-body export, two cut by trim planes.

    With the cut spheres' frames scored against the trim planes alone, a
    pole lies on a neighbour sphere's circle, and that face reads back as
    three faces of the wrong volume, with and without parameter curves.
    Scored against the neighbours' circles too, it reads back.
    """
    from cqcell.cad import fuse, seams

    spec = json.loads((DATA / "merged_trim_hub.json").read_text())
    spheres = [(np.array(c), r, None, [np.array(k) for k in cuts]) for c, r, cuts in spec["spheres"]]
    stubs = [(np.array(m), np.array(e), a, b, [np.array(k) for k in cuts]) for m, e, a, b, cuts in spec["stubs"]]
    hub = build_hub(spheres, stubs, 1e-6)
    for pcurves in (False, True):
        write_step(hub, tmp_path / "hub.step", pcurves=pcurves)
        assert check_step(tmp_path / "hub.step", volume(hub), expected_faces=face_count(hub))["ok"]
    planes_only = seams.cut_seam_frame
    monkeypatch.setattr(fuse, "cut_seam_frame", lambda c, r, cuts, dirs, others=(): planes_only(c, r, cuts, dirs))
    plain = _fused_hub(_hub_parts(spheres, stubs, -1), 0.0, _middle_discs(spheres, stubs))
    for pcurves in (False, True):
        write_step(plain, tmp_path / "plain.step", pcurves=pcurves)
        assert not check_step(tmp_path / "plain.step", volume(plain))["ok"]
