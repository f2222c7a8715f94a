"""Node sphere radii shared by the B-rep and the mesh engine, so both build the same lattice.

A node's sphere is at least ``node_scale`` times its largest strut radius,
and large enough to hold where its struts overlap each other, up to
``max_node_scale`` (3) strut radii. Struts that meet at a narrow angle
overlap further out than that; at the cap their holes on the sphere
overlap too, and the node needs a boolean (a hub) in the B-rep and in the
mesh. Where a sphere of up to :data:`PARTING_SCALE` strut radii parts those
holes, the sphere gets the smallest radius that does (:func:`parted_radii`):
the node is then a sphere with one circular hole per strut, built without a
boolean, at the cost of a slightly larger node.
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


PARTING_SCALE = 4.0
"""Largest sphere, in strut radii, that :func:`parted_radii` grows a node to."""
PARTING_GAP = 0.02
"""Radians between the rims of parted holes: four times the B-rep's own margin, so that rounding never joins them."""
END_SHARE = 0.9
"""Share of a strut's length its two end circles may take once a sphere grows (the face-by-face build needs 0.98)."""


def _parting_radius(dirs: np.ndarray, r: np.ndarray, cap: float) -> float:
    """The smallest sphere radius at which holes of radii ``r`` (k,) around unit ``dirs`` (k, 3) are :data:`PARTING_GAP` apart; inf above ``cap``.

    A strut of radius r leaves a sphere of radius R through a hole of angular radius asin(r / R).
    """
    i, j = np.triu_indices(len(dirs), 1)
    room = np.arccos(np.clip(np.einsum("ij,ij->i", dirs[i], dirs[j]), -1.0, 1.0)) - PARTING_GAP

    def overlap(R: np.ndarray) -> np.ndarray:
        return np.arcsin(np.minimum(r[i] / R, 1.0)) + np.arcsin(np.minimum(r[j] / R, 1.0)) - room

    if (room <= 0).any() or (overlap(np.full(len(i), cap)) > 0).any():
        return np.inf
    lo, hi = np.maximum(r[i], r[j]), np.full(len(i), cap)
    for _ in range(40):  # bisection per pair: overlap falls as R grows
        mid = 0.5 * (lo + hi)
        bad = overlap(mid) > 0
        lo, hi = np.where(bad, mid, lo), np.where(bad, hi, mid)
    return float(hi.max())


def parted_radii(nodes: np.ndarray, struts: np.ndarray, radii_ends: np.ndarray, R: np.ndarray, which: np.ndarray) -> np.ndarray:
    """(n,) float: ``R`` with each node of ``which`` ((n,) bool) grown until its strut holes part, where that is allowed.

    A node grows to at most :data:`PARTING_SCALE` times its largest strut
    radius, and not where its struts would then be too short for their two
    end circles (:data:`END_SHARE`) or its sphere would reach a neighbour's.
    Nodes whose holes already part, and free ends, keep their radius.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    R : (n,) float
        The radii before.
    which : (n,) bool
        The nodes that may grow.
    """
    length = np.linalg.norm(nodes[struts[:, 1]] - nodes[struts[:, 0]], axis=1)
    d = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / length[:, None]
    ends = np.concatenate([struts[:, 0], struts[:, 1]])
    dirs = np.concatenate([d, -d])
    radius = np.concatenate([radii_ends[:, 0], radii_ends[:, 1]])
    order = np.argsort(ends, kind="stable")
    ends, dirs, radius = ends[order], dirs[order], radius[order]
    bounds = np.flatnonzero(np.r_[True, ends[1:] != ends[:-1], True])
    out = R.copy()
    for s, e in zip(bounds[:-1], bounds[1:]):
        v, r = int(ends[s]), radius[s:e]
        if e - s < 2 or not which[v]:
            continue
        want = _parting_radius(dirs[s:e], r, PARTING_SCALE * float(r.max()))
        if np.isfinite(want):
            out[v] = max(R[v], want)
    for _ in range(3):
        # A strut whose end circles take most of its length, or whose spheres touch, keeps its ends as they were.
        ra, rb = out[struts[:, 0]], out[struts[:, 1]]
        ta = np.sqrt(np.maximum(ra**2 - radii_ends[:, 0] ** 2, 0.0))
        tb = np.sqrt(np.maximum(rb**2 - radii_ends[:, 1] ** 2, 0.0))
        bad = ((ta + tb > END_SHARE * length) | (ra + rb >= length)) & ((ra > R[struts[:, 0]]) | (rb > R[struts[:, 1]]))
        if not bad.any():
            break
        back = np.unique(struts[bad].ravel())
        out[back] = R[back]
    return out
