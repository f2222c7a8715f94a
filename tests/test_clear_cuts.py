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
    moved_lay, moved = cleared_layout(nodes, struts, radii, lay, k)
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
