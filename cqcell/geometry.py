"""Small geometric helpers shared by the surface and lattice stages."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def cluster_points(points: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge points closer than an absolute tolerance (transitively).

    Parameters
    ----------
    points : (n, d) float
    tolerance : float

    Returns
    -------
    first : (u,) int
        Index of the first point of each cluster, in order of first appearance.
    index_map : (n,) int
        Cluster of each point, numbered by first appearance (deterministic).
    """
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    first = np.full(labels.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[labels]


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """(k,) float: shortest distance between segments p0-p1 and q0-q1, row by row (k, 3)."""
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    s = np.where(denom > 1e-300, np.clip((b * f - c * e) / np.where(denom > 1e-300, denom, 1), 0, 1), 0.0)
    t = (b * s + f) / np.maximum(e, 1e-300)
    # Clamp t and recompute s where t left [0, 1].
    t_c = np.clip(t, 0, 1)
    s = np.where(t != t_c, np.clip((b * t_c - c) / np.maximum(a, 1e-300), 0, 1), s)
    cp = p0 + s[:, None] * d1
    cq = q0 + t_c[:, None] * d2
    return np.linalg.norm(cp - cq, axis=1)
