"""Sample counts against hand-computed values (thesis §3.2)."""

from __future__ import annotations

import math

import numpy as np

from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import SampleKind, estimate_sample_count, sample, segment_divisions


def test_line_divisions_by_hand():
    # ceil(length / increment), raised to at least 2; exact multiples do not round up.
    assert segment_divisions(np.array([1.0, 0.1, 2.0, 2.05]), 0.5).tolist() == [2, 2, 4, 5]


def test_single_triangle_counts_by_hand():
    # Right triangle v1=(0,0,0), v2=(4,0,0), v3=(4,3,0): sides 1-2 = 4 and 2-3 = 3 share vertex 2.
    tri = np.array([[[0, 0, 0], [4, 0, 0], [4, 3, 0]]], float)
    s, _ = surface_from_triangles(tri)
    smp = sample(s, 1.0)
    # Edges 4, 3, 5 -> 4, 3, 5 pieces -> 3 + 2 + 4 interior points.
    assert smp.count(SampleKind.EDGE) == 9
    # n = max(ceil(4), ceil(3)) = 4 rows k = 1..3 between points k/4 along both sides from vertex 2;
    # row k joins (4 - k, 0) to (4, 3k/4): length 5k/4 -> max(2, ceil(1.25k)) pieces -> 1, 2, 3 interior points.
    expected_face = sum(max(2, math.ceil(1.25 * k)) - 1 for k in (1, 2, 3))
    assert smp.count(SampleKind.FACE) == expected_face == 6
    assert smp.count(SampleKind.VERTEX) == 3
    # Every face sample lies inside the triangle and refers to it.
    f = smp.points[smp.kind == SampleKind.FACE]
    assert np.all(smp.ref[smp.kind == SampleKind.FACE] == 0)
    assert np.all((f[:, 0] <= 4 + 1e-12) & (f[:, 1] >= -1e-12) & (f[:, 1] <= 0.75 * f[:, 0] + 1e-12))


def test_shared_edges_sampled_once_and_refs_valid():
    tris = np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]]], float)
    s, _ = surface_from_triangles(tris)
    smp = sample(s, 0.25)
    e = smp.ref[smp.kind == SampleKind.EDGE]
    # 5 unique edges: four of length 1 (4 pieces, 3 points) and the diagonal sqrt(2) (6 pieces, 5 points).
    assert len(e) == 4 * 3 + 5
    assert set(e.tolist()) == set(range(len(s.edges)))


def test_vectorised_speed_and_estimate():
    import time

    from cqcell.shapes import hemisphere

    s, _ = surface_from_triangles(hemisphere())
    t = time.perf_counter()
    smp = sample(s, 0.01)
    assert time.perf_counter() - t < 1.0
    est = estimate_sample_count(s, 0.01)
    assert 0.5 < est / len(smp) < 2.0
