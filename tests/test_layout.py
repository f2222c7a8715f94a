"""Node spheres grown to part strut holes that would otherwise need a boolean hub."""

from __future__ import annotations

import numpy as np
from OCP.TopAbs import TopAbs_SOLID

from cqcell.cad.fuse import fuse_lattice
from cqcell.cad.solids import count, is_valid
from cqcell.mesh_out.stl import lattice_mesh
from cqcell.truss.hubs import HOLE_MARGIN, clean_nodes, end_rings, hole_slack_blocks, hub_layout
from cqcell.truss.layout import PARTING_GAP, boolean_nodes, lattice_layout

R_STRUT = 0.1
SPREAD = np.radians(32.0)  # the fan's struts this far apart: at the 3 r cap, the middle hole overlaps both others


def _fan(length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A node at the origin with three struts fanned in the xy-plane and one straight down, all free at their far ends."""
    dirs = [(np.cos(a), np.sin(a), 0.0) for a in (-SPREAD, 0.0, SPREAD)] + [(0.0, 0.0, -1.0)]
    nodes = np.vstack([np.zeros(3), length * np.array(dirs)])
    struts = np.array([[0, k] for k in range(1, len(nodes))])
    return nodes, struts, np.full((len(struts), 2), R_STRUT)


def _slack(nodes, struts, radii, layout) -> float:
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / layout.length[:, None]
    t, rho = end_rings(struts, radii, layout.R, layout.length)
    for v, _, _, slack in hole_slack_blocks(struts, u, t, rho):
        if v[0] == 0:
            return float(slack[0].min())
    raise AssertionError("no node 0")


def test_a_node_whose_holes_overlap_in_a_chain_grows_just_enough_to_part_them():
    nodes, struts, radii = _fan(5.0)
    before = hub_layout(nodes, struts, radii, True, 1.3)
    assert np.isclose(before.R[0], 3 * R_STRUT) and _slack(nodes, struts, radii, before) < 0
    assert boolean_nodes(nodes, struts, radii, before).tolist() == [True] + [False] * 4
    after = lattice_layout(nodes, struts, radii, True, 1.3)
    # The smallest sphere at which two neighbouring holes, asin(r / R) each, are PARTING_GAP apart.
    want = R_STRUT / np.sin(0.5 * (SPREAD - PARTING_GAP))
    assert after.parted == 1 and np.isclose(after.R[0], want, rtol=1e-6) and 3 * R_STRUT < want < 4 * R_STRUT
    assert np.array_equal(after.R[1:], before.R[1:])
    assert np.isclose(_slack(nodes, struts, radii, after), PARTING_GAP, atol=1e-6)
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / after.length[:, None]
    t, rho = end_rings(struts, radii, after.R, after.length)
    assert clean_nodes(len(nodes), struts, after.labels, after.length, u, t, rho, HOLE_MARGIN)[0]
    assert not boolean_nodes(nodes, struts, radii, after).any()


def test_a_node_stays_as_it_was_where_growing_leaves_its_struts_too_short():
    nodes, struts, radii = _fan(0.45)  # the grown sphere's end circles would take more than END_SHARE of each strut
    before = hub_layout(nodes, struts, radii, True, 1.3)
    after = lattice_layout(nodes, struts, radii, True, 1.3)
    assert after.parted == 0 and np.array_equal(after.R, before.R)


def test_the_grown_node_is_built_face_by_face_as_one_valid_solid_of_the_meshs_volume():
    nodes, struts, radii = _fan(2.0)
    res = fuse_lattice(nodes, struts, radii)
    assert res.hubs == 0 and res.direct_nodes == len(nodes)
    assert count(res.shape, TopAbs_SOLID) == 1 and is_valid(res.shape)
    mesh, how = lattice_mesh(nodes, struts, radii, lattice_layout(nodes, struts, radii, True, 1.3), True, 48)
    assert how["method"] == "stitched" and how["union_hubs"] == 0 and how["check"].ok
    assert np.isclose(mesh.volume, res.volume, rtol=2e-3)
