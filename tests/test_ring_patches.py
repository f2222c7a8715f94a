"""Annular partitions: rows of quads from the inner loop to the outer one."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.mesh.quality import quad_skew_aspect
from cqcell.mesh.ring_patches import RingSides, ring_constraints


def _annulus(r0: float, r1: float, L: float):
    """A flat annulus of radii r0 < r1 as an open surface, and its mesh with the patch mesher."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh

    r = np.linspace(r0, r1, 13)
    t = np.linspace(0.0, 2 * np.pi, 97)[:-1]
    R, T = np.meshgrid(r, t, indexing="ij")
    p = np.stack([R * np.cos(T), R * np.sin(T), np.zeros_like(R)], -1)
    tris = []
    for i in range(len(r) - 1):
        for j in range(len(t)):
            k = (j + 1) % len(t)
            tris += [[p[i, j], p[i + 1, j], p[i + 1, k]], [p[i, j], p[i + 1, k], p[i, k]]]
    cfg = Config(cell_size=L, offset=0.1)
    s = prepare(np.array(tris), cfg).surface
    return s, build_surface_mesh(s, None, L, cfg.angle_criterion, mesher=Mesher.PATCHES)


def _loop_counts(m) -> list[int]:
    """Segments on each boundary loop of a quad mesh, largest first."""
    e = np.sort(np.stack([m.quads, np.roll(m.quads, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    e, count = np.unique(e, axis=0, return_counts=True)
    rim = e[count == 1]
    r = np.linalg.norm(m.points[rim].mean(axis=1)[:, :2], axis=1)
    inner = r < r.mean()
    return sorted([int((~inner).sum()), int(inner.sum())], reverse=True)


@pytest.mark.parametrize("r0, r1, L", [(1.0, 1.25, 0.1), (1.0, 1.2, 0.05)])
def test_a_narrow_annulus_is_rings_of_quads_with_one_count_on_both_loops(r0, r1, L):
    """Loops within 1.3 : 1 share their count: every spoke runs straight out, and the quads are square in angle."""
    s, m = _annulus(r0, r1, L)
    assert len(m.tris) == 0
    assert not any(m.conformity().values()), m.conformity()
    outer, inner = _loop_counts(m)
    assert outer == inner and len(m.quads) % outer == 0  # whole rings of quads
    skew, ar = quad_skew_aspect(m.points[m.quads])
    assert skew.mean() < 0.5 and ar.mean() < 1.3
    q = m.points[m.quads]
    area = 0.5 * np.abs(np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])[:, 2]).sum()
    # The loops' chords cut off a little of the outer disc and add a little of the hole; nothing overlaps.
    assert area == pytest.approx(s.areas.sum(), rel=0.01)


@pytest.mark.parametrize("r0, r1, L", [(1.0, 1.8, 0.2), (1.0, 4.0, 0.3), (0.5, 3.0, 0.25)])
def test_a_wide_annulus_grows_its_rows_by_wedges(r0, r1, L):
    """Loops 1.8, 4 and 6 to 1: each loop keeps a count near its length over L, and the rows between grow by wedges."""
    s, m = _annulus(r0, r1, L)
    assert len(m.tris) == 0
    assert not any(m.conformity().values()), m.conformity()
    outer, inner = _loop_counts(m)
    assert (outer + inner) % 2 == 0 and outer > 1.5 * inner
    assert abs(outer - 2 * np.pi * r1 / L) <= 2 and abs(inner - 2 * np.pi * r0 / L) <= 3
    skew, ar = quad_skew_aspect(m.points[m.quads])
    assert skew.mean() < 5.0 and ar.mean() < 1.15
    q = m.points[m.quads]
    area = 0.5 * np.abs(np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])[:, 2]).sum()
    assert area == pytest.approx(s.areas.sum(), rel=0.01)


def test_ring_constraints_tie_the_two_loops_one_way_or_the_other():
    equal, even = ring_constraints([RingSides(3, (1, 2), (4,), True), RingSides(5, (6,), (7, 8), False)])
    assert equal == [([1, 2], [4])]
    assert even == [[6, 7, 8]]


def test_a_cadquery_washer_meshes_in_quads_alone(tmp_path):
    """Its two faces are annuli of radii 6 and 10; the grid mesher had left 112 triangles of 658 elements on them."""
    import cadquery as cq

    from cqcell.config import Config
    from cqcell.pipeline import run

    path = tmp_path / "washer.step"
    cq.exporters.export(cq.Workplane("XY").circle(10).circle(6).extrude(2), str(path))
    m = run(str(path), Config(cell_size=1.0, offset=0.5), None, until="mesh").mesh
    assert len(m.tris) == 0 and len(m.quads) > 0
    assert not any(m.conformity().values()), m.conformity()
