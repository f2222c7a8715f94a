"""Tapering four-sided partitions: rows of quads whose count grows by wedges."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.mesh.quality import conformity, polygon_areas, quad_skew_aspect, side_lengths
from cqcell.mesh.taper_patches import row_counts, strip_quads, taper_nodes, taper_quads, wedge_places


def _valence(quads: np.ndarray, n: int) -> np.ndarray:
    e = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    e = np.unique(e, axis=0)
    return np.bincount(e.ravel(), minlength=n)


def low_pts(n: int) -> np.ndarray:
    return np.c_[np.linspace(0.0, 5.0, n + 1), np.zeros(n + 1)]


@pytest.mark.parametrize("lower, upper", [(5, 5), (5, 7), (5, 11), (1, 3), (2, 8)])
def test_a_strip_tiles_the_band_between_its_rows_with_one_wedge_per_two_segments(lower, upper):
    low = low_pts(lower)
    up = np.c_[np.linspace(0.0, 5.0, upper + 1), np.ones(upper + 1)]
    pts = np.vstack([low, up])
    low, up = np.arange(lower + 1), lower + 1 + np.arange(upper + 1)
    quads, irregular = strip_quads(low, up, wedge_places(low, up, (upper - lower) // 2, narrow=low_pts(lower), taken=[]))
    assert len(irregular) == 2 * ((upper - lower) // 2) or upper - lower > 2 * (lower - 1)  # one lower and one upper node per wedge
    w = (upper - lower) // 2
    assert len(quads) == lower + w
    area = polygon_areas(pts, quads)
    assert (area > 0).all() and area.sum() == pytest.approx(5.0, rel=1e-12)  # counter-clockwise, no overlap, no gap
    # Every segment of both rows and the strip's two ends are used once; every other edge twice.
    edges = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    e, count = np.unique(edges, axis=0, return_counts=True)
    on_rows = ((e[:, 0] <= lower) & (e[:, 1] <= lower)) | ((e[:, 0] > lower) & (e[:, 1] > lower))
    ends = [[0, lower + 1], [lower, lower + 1 + upper]]
    outline = on_rows | (e[:, None, :] == np.array(ends)[None]).all(axis=2).any(axis=1)
    assert (count[outline] == 1).all() and (count[~outline] == 2).all()
    assert int(outline.sum()) == lower + upper + 2


def test_row_counts_follow_the_rows_widths_in_whole_wedges():
    widths = np.array([5.0, 5.1, 5.0, 6.2, 7.5, 8.8, 10.0, 11.0])
    n = row_counts(widths, 5, 11, 1.0)
    assert n.tolist() == [5, 5, 5, 7, 7, 9, 11, 11]  # the end strips keep their counts
    # A band wider in its middle than along either side grows and shrinks again.
    bulge = row_counts(np.array([6.0, 6.5, 8.0, 10.2, 10.0, 7.9, 6.4, 6.0]), 6, 6, 1.0)
    assert bulge.tolist() == [6, 6, 8, 10, 10, 8, 6, 6]
    assert (bulge % 2 == 0).all()


@pytest.mark.parametrize("grows", [True, False])
def test_a_flat_trapezoid_fills_without_gaps_and_its_irregular_nodes_pair_up(grows):
    # The narrow side 2 wide in 4 segments, the wide one 5 wide in 10, 3 high in 6 rows: three wedges.
    m, a, c = (6, 4, 10) if grows else (6, 10, 4)
    y = np.linspace(0.0, 3.0, m + 1)
    half = 1.0 + 1.5 * y / 3.0 if grows else 2.5 - 1.5 * y / 3.0
    bottom = np.c_[np.linspace(-half[0], half[0], a + 1), np.zeros(a + 1)]
    top = np.c_[np.linspace(-half[-1], half[-1], c + 1), np.full(c + 1, 3.0)]
    left, right = np.c_[-half, y], np.c_[half, y]
    widths = 2 * half
    counts = row_counts(widths, a, c, 0.5)
    rows = taper_nodes(bottom, right, top, left, counts)
    assert counts[0] == a and counts[-1] == c and all(len(r) == k + 1 for r, k in zip(rows, counts))
    numbers, first = [], 0
    for r in rows:
        numbers.append(first + np.arange(len(r)))
        first += len(r)
    pts = np.vstack(rows)
    quads = taper_quads(numbers, rows)
    area = polygon_areas(pts, quads)
    assert (area > 0).all() and area.sum() == pytest.approx(0.5 * (2.0 + 5.0) * 3.0, rel=1e-9)
    boundary = np.zeros(len(pts), dtype=bool)
    boundary[numbers[0]] = boundary[numbers[-1]] = True
    boundary[[r[0] for r in numbers]] = boundary[[r[-1] for r in numbers]] = True
    assert not any(conformity(quads, np.zeros((0, 3), np.int64), boundary).values())
    val = _valence(quads, len(pts))[~boundary]
    # Each wedge adds a valence-3 and a valence-5 node, unless stacked wedges meet at one node and cancel.
    assert np.count_nonzero(val == 3) == np.count_nonzero(val == 5) <= 3 and np.count_nonzero((val < 3) | (val > 5)) == 0


def test_the_thesis_conic_meshes_in_pure_quads_through_its_tapering_strips(thesis):
    """Its four strips taper 2.3 to 1: with one count per side they had stretched cells, and the grid left 8 % triangles."""
    from cqcell.mesh.build import build_surface_mesh
    from cqcell.shapes import conic
    from cqcell.surface.load import surface_from_triangles

    inp = next(e for e in thesis["examples"] if e["name"] == "conic")["inputs"]
    L = inp["element_side"]
    s, _ = surface_from_triangles(conic())
    m = build_surface_mesh(s, None, L, inp["angle_criterion_rad"])
    assert len(m.tris) == 0
    assert not any(m.conformity().values()), m.conformity()
    skew, ar = quad_skew_aspect(m.points[m.quads])
    side = side_lengths(m.points, m.quads).mean() / L
    assert skew.mean() < 2.5 and ar.mean() < 1.10 and abs(side - 1.0) < 0.02


def test_a_flat_quarter_annulus_is_one_tapering_patch():
    """Inner arc 1, outer 3: opposite sides taper 3 to 1, and every quad is kept."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh

    r = np.linspace(1.0, 3.0, 17)
    t = np.linspace(0.0, np.pi / 2, 49)
    R, T = np.meshgrid(r, t, indexing="ij")
    p = np.stack([R * np.cos(T), R * np.sin(T), np.zeros_like(R)], -1)
    tris = []
    for i in range(len(r) - 1):
        for j in range(len(t) - 1):
            a, b, c, d = p[i, j], p[i + 1, j], p[i + 1, j + 1], p[i, j + 1]
            tris += [[a, b, c], [a, c, d]]
    cfg = Config(cell_size=0.25, offset=0.1)
    s = prepare(np.array(tris), cfg).surface
    m = build_surface_mesh(s, None, 0.25, cfg.angle_criterion, mesher=Mesher.PATCHES)
    assert len(m.tris) == 0 and m.partitions.count == 1
    assert not any(m.conformity().values())
    q = m.points[m.quads]
    area = 0.5 * np.abs(np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])[:, 2]).sum()
    assert 0.999 * s.areas.sum() < area <= s.areas.sum() * (1 + 1e-9)  # the arcs' chords cut off a little, nothing overlaps
    skew, ar = quad_skew_aspect(q)
    assert skew.mean() < 4.0 and ar.mean() < 1.15
