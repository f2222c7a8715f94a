"""Cut points of struts that leave a hub node at small angles: moved to where the struts part, so the stitched STL needs no merge."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.geometry import row_norms
from cqcell.mesh_out.stitch import polygon_scale, strut_frames
from cqcell.mesh_out.stl import lattice_manifold, lattice_mesh
from cqcell.truss.clear_cuts import cleared_layout
from cqcell.truss.hubs import hub_layout

SEGMENTS = 24


def _fan(step_deg: float, length: float = 0.3, r: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A node with three struts fanned ``step_deg`` apart and one opposite: its holes overlap, so it is a union hub."""
    ang = np.radians([0.0, step_deg, 2 * step_deg])
    tips = np.column_stack([length * np.cos(ang), length * np.sin(ang), np.zeros(3)])
    nodes = np.vstack([[0.0, 0.0, 0.0], tips, [-length, 0.0, 0.0]])
    struts = np.array([[0, 1], [0, 2], [0, 3], [0, 4]])
    return nodes, struts, np.full((4, 2), r)


def test_a_moved_cut_ring_lies_outside_the_nodes_other_struts():
    nodes, struts, radii = _fan(9.0)
    lay = hub_layout(nodes, struts, radii, True, 1.0)
    k = polygon_scale(SEGMENTS)
    moved_lay, moved, _ = cleared_layout(nodes, struts, radii, lay, k)
    assert moved == 3  # the three fanned struts; the opposite one was clear already
    rho = k * radii[:, 0]
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / lay.length[:, None]
    frames = strut_frames(u)
    ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    for s in range(3):
        t = float(np.linalg.norm(moved_lay.M[s]))
        ring = moved_lay.M[s] + rho[s] * (np.cos(ang)[:, None] * frames[s, :, 0] + np.sin(ang)[:, None] * frames[s, :, 1])
        for j in range(3):
            if j == s:
                continue
            along = ring @ u[j]
            off_axis = row_norms(ring - along[:, None] * u[j])
            assert np.all(off_axis > rho[j]), (s, j, off_axis.min(), rho[j])
        assert t > float(np.linalg.norm(lay.M[s]))  # moved away from the node, not towards it
        assert t < lay.length[s] - lay.R[struts[s, 1]]  # and still outside the far node's sphere


@pytest.mark.parametrize("step", [9.0, 14.0])
def test_a_fan_of_struts_stitches_without_merging_hubs(step):
    nodes, struts, radii = _fan(step)
    lay = hub_layout(nodes, struts, radii, True, 1.0)
    mesh, info = lattice_mesh(nodes, struts, radii, lay, True, SEGMENTS)
    assert info["method"] == "stitched" and info["check"].ok
    assert info["struts_merged_into_hubs"] == 0
    assert (info["cut_points_moved"] > 0) == (step == 9.0)  # at 14° the middles of the struts are clear already
    union = lattice_manifold(nodes, struts, radii, lay.R, SEGMENTS, None)
    assert mesh.volume == pytest.approx(union.volume(), rel=2e-4)  # the same solid as one batch union


# Diamond cells squeezed beside a hole of a filleted 40 x 30 x 10 mm block (cell 5, layer 2.5): node 6 leaves its
# two struts at a narrow angle for nodes 5 and 7, whose spheres touch.
_SQUEEZED_NODES = np.array(
    [
        [-7.0111252182078445, -0.7358405316866334, 2.957111464870245],
        [-7.062686930399687, -0.7331584985912278, 3.244235584120969],
        [-8.059317696442186, -1.2165931034499375, 3.8281865958701617],
        [-7.945633709899559, -1.235000618524651, 3.968387250487014],
        [-7.76382146144608, -0.6317179147220856, 3.972309777645248],
        [-7.470015457594037, -0.9355888399756219, 3.5520203991840593],
        [-7.133497883021154, -1.1039645885439682, 3.024969967524692],
        [-7.51396702281739, -0.9270555907121167, 3.4101390420629523],
    ]
)
_SQUEEZED_STRUTS = np.array([[0, 7], [1, 5], [2, 7], [3, 5], [4, 5], [5, 6], [6, 7]])


@pytest.mark.parametrize("direct", [True, False], ids=["face-by-face", "every-hub-by-boolean"])
def test_the_brep_glues_struts_that_part_nowhere_by_joining_their_hubs(direct):
    # Where a strut's cut lies inside another strut of its hub everywhere between its nodes, its middle disc was
    # covered in part on one side and whole on the other: glue mode full gave two solids, and on the whole block
    # the full boolean that joined them took 92 s. Their two hubs are now one.
    from OCP.TopAbs import TopAbs_SOLID

    from cqcell.cad.fuse import fuse_lattice
    from cqcell.cad.solids import count, is_valid

    nodes, struts = _SQUEEZED_NODES, _SQUEEZED_STRUTS
    radii = np.full((len(struts), 2), 0.05225714506943605)
    lay = hub_layout(nodes, struts, radii, True, 1.0)
    assert cleared_layout(nodes, struts, radii, lay, 1.0)[2][[5, 6]].all()
    res = fuse_lattice(nodes, struts, radii, True, 1.0, direct=direct)
    assert count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)
    assert res.glue_mode in ("full", "none"), res.glue_mode
    union = lattice_manifold(nodes, struts, radii, lay.R, SEGMENTS)
    assert abs(res.volume / union.volume() - 1) < 0.01


def test_a_batch_union_of_cells_much_wider_than_the_layer_says_why_and_the_advice_clears_it(tmp_path, caplog):
    # Thesis cells four times wider than the layer is thick meet at narrow angles: most struts have no point, clear of
    # their neighbours, at which their two hubs could part, and the STL unites everything in one batch.
    import logging

    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    def stl(cell, offset):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="cqcell"):
            res = run(half_cylinder(), Config(cell_size=cell, offset=offset, stl_only=True), tmp_path / f"{cell}-{offset}", figures=False)
        said = [r.getMessage() for r in caplog.records if "overlap another strut of their node" in r.getMessage()]
        return res.report, said

    report, said = stl(0.4, 0.1)
    assert report["stl"]["method"] == "batch union" and report["stl"]["ok"]
    assert report["stl"]["struts_overlapping_a_neighbour"] > 0.5 * report["lattice"]["struts"] and len(said) == 1
    assert "in cells 4 times wider than the layer is thick" in said[0] and "--offset (0.2)" in said[0]
    report, said = stl(0.2, 0.1)  # the advice
    assert report["stl"]["method"] == "stitched" and not said
    assert report["stl"]["struts_overlapping_a_neighbour"] < 0.1 * report["lattice"]["struts"]
