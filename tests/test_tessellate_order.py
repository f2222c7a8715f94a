"""A B-rep part is read alike whatever order its file lists its faces and triangles in."""

from __future__ import annotations

import numpy as np
import pytest

from cqcell.cad.tessellate import _canonical_triangles, tessellate


def _cylinder_grid(rng: np.random.Generator, other_diagonal: np.ndarray) -> np.ndarray:
    """(f, 3, 3) triangles of a grid on a cylinder, each cell split along either diagonal, in random order and rotation."""
    t = np.linspace(0.0, np.pi, 9)
    z = np.linspace(0.0, 2.0, 5)
    p = np.stack([np.cos(t)[:, None] + 0 * z, np.sin(t)[:, None] + 0 * z, 0 * t[:, None] + z], axis=-1)
    tris = []
    for i in range(len(t) - 1):
        for j in range(len(z) - 1):
            a, b, c, d = p[i, j], p[i + 1, j], p[i + 1, j + 1], p[i, j + 1]
            tris += [[a, b, d], [b, c, d]] if other_diagonal[i, j] else [[a, b, c], [a, c, d]]
    tris = np.array(tris)[rng.permutation(2 * (len(t) - 1) * (len(z) - 1))]
    roll = rng.integers(0, 3, len(tris))
    return np.stack([np.roll(x, -r, axis=0) for x, r in zip(tris, roll)])


def _normal(t: np.ndarray) -> np.ndarray:
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return n / np.linalg.norm(n, axis=1)[:, None]


def test_a_cylinder_grid_split_either_way_comes_out_the_same():
    """A grid cell on a cylinder is a rectangle: its four corners are cocircular, and a mesher may split it either way."""
    rng = np.random.default_rng(3)
    first = _canonical_triangles(_cylinder_grid(rng, rng.random((8, 4)) < 0.5), 1e-9)
    second = _canonical_triangles(_cylinder_grid(rng, rng.random((8, 4)) < 0.5), 1e-9)
    np.testing.assert_array_equal(first, second)
    # Still the same surface, wound the same way (outwards, as built).
    outwards = np.sign(np.einsum("ij,ij->i", _normal(first), first.mean(axis=1) * [1, 1, 0]))
    assert abs(outwards.sum()) == len(first)
    area = np.linalg.norm(np.cross(first[:, 1] - first[:, 0], first[:, 2] - first[:, 0]), axis=1).sum() / 2
    assert area == pytest.approx(2.0 * 8 * 2 * np.sin(np.pi / 16), rel=1e-12)


def test_a_quad_that_is_no_tie_keeps_its_diagonal():
    """A kite's diagonals are no tie: the mesher's choice stands."""
    a, b, c, d = np.array([[0.0, 0, 0], [2, -1, 0], [3, 0, 0], [2, 1, 0]])
    got = _canonical_triangles(np.array([[a, b, c], [a, c, d]]), 1e-9)
    edges = {tuple(sorted(map(tuple, np.round(t[[i, (i + 1) % 3]], 9)))) for t in got for i in range(3)}
    assert (tuple(a), tuple(c)) in edges


def test_a_part_read_with_its_faces_in_another_order_gives_the_same_triangles():
    import cadquery as cq

    part = (
        cq.Workplane("XY")
        .box(30, 20, 10)
        .edges("|Z")
        .fillet(4)
        .faces(">Z")
        .workplane()
        .rect(12, 8)
        .cutBlind(-4)
        .faces(">Z")
        .edges("not(<X or >X or <Y or >Y)")
        .fillet(1)
        .val()
    )
    faces = part.Faces()
    shuffled = cq.Solid.makeSolid(cq.Shell.makeShell([faces[i] for i in np.random.default_rng(0).permutation(len(faces))]))
    assert shuffled.isValid() and shuffled.Volume() == pytest.approx(part.Volume(), rel=1e-9)
    a, b = tessellate([part], 0.05), tessellate([shuffled], 0.05)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    np.testing.assert_array_equal(a.face_ids, b.face_ids)
