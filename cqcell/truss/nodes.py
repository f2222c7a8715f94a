"""Node sphere radii shared by the B-rep and the mesh engine, so both build the same lattice.

A node's sphere is at least ``node_scale`` times its largest strut radius,
and large enough to hold where its struts overlap each other, up to
``max_node_scale`` (3) strut radii. Struts that meet at a narrow angle
overlap further out than that; at the cap their holes on the sphere
overlap too. :mod:`cqcell.truss.layout` grows such spheres where that
parts the holes.
"""

from __future__ import annotations

import numpy as np


def node_radii(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, node_scale: float, max_node_scale: float = 3.0) -> np.ndarray:
    """(n,) float: sphere radius per node (see the module docstring).

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    node_scale : float
        Smallest sphere radius as a multiple of the node's largest strut radius.
    max_node_scale : float
        Largest multiple used to swallow strut overlaps.
    """
    n = len(nodes)
    rmax = np.zeros(n)
    np.maximum.at(rmax, struts[:, 0], radii_ends[:, 0])
    np.maximum.at(rmax, struts[:, 1], radii_ends[:, 1])
    d = nodes[struts[:, 1]] - nodes[struts[:, 0]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # Directions leaving each node, grouped by node.
    ends = np.concatenate([struts[:, 0], struts[:, 1]])
    dirs = np.concatenate([d, -d])
    order = np.argsort(ends, kind="stable")
    ends, dirs = ends[order], dirs[order]
    bounds = np.flatnonzero(np.r_[True, ends[1:] != ends[:-1], True])
    out = node_scale * rmax
    for s, e in zip(bounds[:-1], bounds[1:]):
        if e - s < 2:
            # A strut's free end counts as two struts in line: a sphere of the strut's own radius would meet it
            # tangentially along its equator, a case OCCT's fuse and STEP reader get wrong (the hub lost its
            # half-strut; the sphere read back 0.3 % off). Its ring then lies 0.2 r from the centre.
            theta = np.pi
        else:
            v = dirs[s:e]
            cos = v @ v.T
            np.fill_diagonal(cos, -1.0)
            theta = float(np.arccos(np.clip(cos.max(), -1.0, 1.0)))
        r = rmax[ends[s]]
        if theta < 1e-6:
            need = max_node_scale * r
        else:
            need = r * np.sqrt(1.0 + (1.0 / np.tan(theta / 2) + 0.2) ** 2)
        out[ends[s]] = max(out[ends[s]], min(need, max_node_scale * r))
    return out
