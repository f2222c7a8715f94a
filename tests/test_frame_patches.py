"""Frames: a partition round one hole, both loops four-sided, as four tapering pieces."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.mesh.frame_patches import frame_axes, piece_quads, quarter_corners


def _rounded_rect(w: float, h: float, r: float, per_arc: int, angle: float = 0.0) -> np.ndarray:
    """(k, 2) clockwise loop of a w x h rectangle with corners of radius r, each arc in ``per_arc`` segments, turned by ``angle``."""
    pts = []
    for cx, cy, a0 in (
        (w / 2 - r, h / 2 - r, 0.0),
        (-w / 2 + r, h / 2 - r, 90.0),
        (-w / 2 + r, -h / 2 + r, 180.0),
        (w / 2 - r, -h / 2 + r, 270.0),
    ):
        a = np.radians(a0 + np.linspace(0.0, 90.0, per_arc + 1))
        pts += list(np.c_[cx + r * np.cos(a), cy + r * np.sin(a)])
    p = np.array(pts)[::-1]
    c, s = np.cos(angle), np.sin(angle)
    return p @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("angle", [0.0, 0.35, np.pi / 4])
def test_frame_axes_follow_a_turned_rectangle(angle):
    axes = frame_axes([_rounded_rect(60, 40, 8, 4, angle)])
    got = np.arctan2(axes[0, 1], axes[0, 0])
    assert np.cos(4 * (got - angle)) == pytest.approx(1.0, abs=1e-9)
    assert axes @ axes.T == pytest.approx(np.eye(2))


def test_a_rounded_rectangle_has_its_corners_at_the_middle_of_its_arcs():
    loop = _rounded_rect(60, 40, 8, 4)
    at, quarter = quarter_corners(loop, frame_axes([loop]))
    assert sorted(quarter.tolist()) == [0, 1, 2, 3]
    # Each arc has 5 nodes; the corner is the middle one (45 degrees round it).
    centres = np.array([[22, 12], [-22, 12], [-22, -12], [22, -12]])
    for p in loop[at]:
        d = np.linalg.norm(centres - p, axis=1)
        k = int(np.argmin(d))
        assert d[k] == pytest.approx(8.0) and abs(abs(p[0] - centres[k, 0]) - abs(p[1] - centres[k, 1])) < 1e-9


def test_a_sharp_rectangle_has_its_corners_at_its_corners():
    loop = np.array([[0, 0], [0, 2], [0, 4], [3, 4], [6, 4], [6, 2], [6, 0], [3, 0]], float)  # clockwise
    at, _ = quarter_corners(loop, frame_axes([loop]))
    assert sorted(map(tuple, loop[at].tolist())) == [(0, 0), (0, 4), (6, 0), (6, 4)]


def test_an_l_shaped_loop_is_not_four_sided():
    loop = np.array([[0, 0], [0, 4], [2, 4], [2, 2], [4, 2], [4, 0]], float)
    assert quarter_corners(loop, frame_axes([loop])) is None


def test_a_piece_puts_its_wedges_by_the_cuts():
    """Rows of 3, 5 and 7 segments: one wedge per strip, the first at the piece's start and the next at its end."""
    rows = [np.arange(4), 10 + np.arange(6), 20 + np.arange(8)]
    q = piece_quads(rows)
    assert len(q) == 3 + 1 + 5 + 1
    valence = np.bincount(q.ravel(), minlength=28)
    assert valence[0] == 2 and valence[3] == 1  # the wedge of the first strip stands on the row's first node
    assert valence[15] == 3 and valence[10] == 2  # and the second's on the middle row's last


def _frame_face(tmp_path, hole: tuple[float, float, float]):
    """A flat 60 x 40 mm plate face with R8 corners round a rounded window (w, h, r), as a STEP file."""
    import cadquery as cq

    w, h, r = hole
    outer = cq.Workplane("XY").rect(60, 40).extrude(1).edges("|Z").fillet(8)
    window = cq.Workplane("XY").rect(w, h).extrude(1).edges("|Z").fillet(r)
    path = tmp_path / "frame.step"
    cq.exporters.export(cq.Workplane().add(outer.cut(window).faces(">Z").val()), str(path))
    return path


@pytest.mark.parametrize("L", [4.0, 6.0])
def test_a_flat_frame_is_one_partition_filled_as_four_pieces(tmp_path, monkeypatch, L):
    """The grid mesher gave this frame 46 % triangles at L = 4 and 75 % at L = 6."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh import build
    from cqcell.mesh.frame_patches import frame_partition

    cfg = Config(cell_size=L, offset=1.0)
    s = prepare(_frame_face(tmp_path, (34, 22, 2)), cfg).surface
    filled = []

    def spy(*args):
        patch = frame_partition(*args)
        filled.append(patch)
        return patch

    monkeypatch.setattr(build, "frame_partition", spy)
    m = build.build_surface_mesh(s, None, L, cfg.angle_criterion, mesher=Mesher.PATCHES)
    assert filled and filled[0] is not None
    patch = filled[0]
    assert len(patch.tris) == 0 and len(patch.quads) > 0
    # The chosen mesh covers the face (1600.5 mm2) and conforms.
    area = sum(
        np.linalg.norm(np.cross(m.points[e[:, 1]] - m.points[e[:, 0]], m.points[e[:, 2]] - m.points[e[:, 0]]), axis=1).sum() / 2
        for e in (m.quads[:, [0, 1, 2]], m.quads[:, [0, 2, 3]], m.tris)
    )
    assert area == pytest.approx(1600.5, rel=0.01)
    assert not any(m.conformity().values())
    assert 100 * len(m.tris) / m.n_elements < 15
