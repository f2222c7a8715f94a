"""Caps (triangles with a corner of 180 degrees) in chains along a crease: the clean-up before an STL is written removes them."""

from __future__ import annotations

import numpy as np
import trimesh

from cqcell.mesh_out.stl import check_mesh, flat_faces, flip_caps, without_flat_faces


def _cube_with_crease_points(c_side: list[float], d_side: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """The unit cube with points inserted along one edge a -> b, fanned from the face on each side.

    The two fans meet the edge at different points, so the strip between
    them is filled with caps: every corner of a cap lies on the edge.
    """
    box = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    v, f = np.asarray(box.vertices, float), np.asarray(box.faces)
    # An edge a -> b used by face (a, b, c); its twin b -> a by (b, a, d).
    for i, tri in enumerate(f.tolist()):
        for k in range(3):
            a, b, c = tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]
            j = next((j for j, t in enumerate(f.tolist()) if j != i and a in t and b in t), None)
            t = f[j].tolist()
            if t[(t.index(b) + 1) % 3] == a and not np.isclose(
                np.cross(v[b] - v[a], v[c] - v[a]) @ np.cross(v[a] - v[b], v[t[(t.index(a) + 1) % 3]] - v[b]),
                np.linalg.norm(np.cross(v[b] - v[a], v[c] - v[a])) ** 2,
            ):
                d = t[(t.index(a) + 1) % 3]
                break
        else:
            continue
        break
    keep = [t for n, t in enumerate(f.tolist()) if n not in (i, j)]
    ps = [len(v) + n for n in range(len(c_side))]
    qs = [len(v) + len(c_side) + n for n in range(len(d_side))]
    pts = [v[a] + s * (v[b] - v[a]) for s in c_side + d_side]
    chain_c = [a, *ps, b]
    chain_d = [b, *qs[::-1], a]
    fan = [[c, x, y] for x, y in zip(chain_c[:-1], chain_c[1:])] + [[d, x, y] for x, y in zip(chain_d[:-1], chain_d[1:])]
    # The strip between the chains: a polygon a -> q.. -> b -> ..p -> a, every corner on the edge, fanned from a.
    loop = [a, *qs, b, *ps[::-1]]
    caps = [[loop[0], x, y] for x, y in zip(loop[1:-1], loop[2:])][::-1]  # the cap beside the cube's face comes last
    return np.vstack([v, pts]), np.array(keep + fan + caps)


def test_a_chain_of_caps_along_a_crease_is_flipped_away_cap_by_cap():
    v, f = _cube_with_crease_points([0.3, 0.6], [])
    before = check_mesh(trimesh.Trimesh(v, f, process=False))
    assert before.watertight and before.degenerate == 2 and np.isclose(before.volume, 1.0)
    # The second cap's neighbour across its long edge is the first cap: it can flip only after the first has.
    f2, flipped = flip_caps(v, f)
    after = check_mesh(trimesh.Trimesh(v, f2, process=False))
    assert flipped == 2
    assert after.ok and after.degenerate == 0 and np.isclose(after.volume, 1.0, rtol=0, atol=1e-12)


def test_caps_that_only_face_each_other_are_collapsed_along_their_line():
    # Fans from both sides meet the edge at different points: each cap's long edge faces another cap, so no flip helps.
    v, f = _cube_with_crease_points([0.4], [0.6])
    before = check_mesh(trimesh.Trimesh(v, f, process=False))
    assert before.watertight and before.degenerate == 2
    f_flipped, _ = flip_caps(v, f)
    assert flat_faces(v, f_flipped).sum() == 2
    assert without_flat_faces(v, f, max_edge=0.3)[1].shape == f.shape  # edges of 0.4 and longer stay
    v2, f2 = without_flat_faces(v, f, max_edge=0.5)
    after = check_mesh(trimesh.Trimesh(v2, f2, process=False))
    assert after.ok and after.degenerate == 0
    assert np.isclose(after.volume, 1.0, rtol=0, atol=1e-12)  # the moved corner stays on the cube's edge
    assert np.all((v2 >= -1e-15) & (v2 <= 1 + 1e-15))
