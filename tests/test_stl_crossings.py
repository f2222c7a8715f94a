"""Struts that cross outside their node sphere, meshed as mirrored tubes cut at their bisector plane, without a union."""

from __future__ import annotations

import igl
import numpy as np
import pytest
import trimesh

from cqcell.mesh_out.crossings import NEAR_PLANE, mirror_maps, mirrored_circles, outward
from cqcell.mesh_out.stitch import polygon_scale, sphere_points, stitched_lattice, strut_frames
from cqcell.mesh_out.stl import lattice_manifold, shell_check, to_trimesh
from cqcell.truss.crossings import crossing_pairs
from cqcell.truss.hubs import clean_nodes, end_rings
from cqcell.truss.layout import lattice_layout

R_STRUT = 0.05
N = 24


def _direction(polar_deg: float, azimuth_deg: float) -> np.ndarray:
    p, a = np.radians(polar_deg), np.radians(azimuth_deg)
    return np.array([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)])


def _chain(spread: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A strut along z from node 0 to node 1, crossing a strut ``spread`` degrees off it at each end; free struts besides."""
    top = np.array([0.0, 0.0, 1.0])
    nodes = [np.zeros(3), top]
    struts = [[0, 1]]
    for centre, d in (
        (0, _direction(spread, 0.0)),  # crosses strut 0 at node 0
        (0, _direction(90.0, 180.0)),
        (0, _direction(120.0, 90.0)),
        (1, -_direction(spread, 90.0)),  # crosses strut 0 at node 1, in another plane
        (1, _direction(60.0, 200.0)),
    ):
        nodes.append(nodes[centre] + 0.8 * d)
        struts.append([centre, len(nodes) - 1])
    struts = np.array(struts)
    return np.array(nodes), struts, np.full((len(struts), 2), R_STRUT)


def _winding(v: np.ndarray, f: np.ndarray, points: np.ndarray) -> np.ndarray:
    return igl.winding_number(np.asarray(v, float), np.asarray(f, np.int64), np.asarray(points, float))


def to_trimesh_of(v: np.ndarray, f: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(v, f, process=False)


def test_a_strut_crossed_at_both_ends_is_meshed_without_a_union_and_counts_its_overlap_once():
    nodes, struts, radii = _chain(26.0)
    layout = lattice_layout(nodes, struts, radii, True, 1.3)
    assert layout.parted == 0  # 26 degrees would need a sphere of 4.6 r to part the holes: the struts cross outside it
    v, f, info = stitched_lattice(nodes, struts, radii, layout, True, N)
    assert info["union_hubs"] == 0 and info["paired_nodes"] == 2
    check, _ = shell_check(to_trimesh_of(v, f))
    assert check.ok and check.watertight and check.winding_consistent and check.bodies == 1
    edges = np.sort(np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    assert (np.unique(edges, axis=0, return_counts=True)[1] == 2).all()
    # The union of the same polygonal pieces: our tubes cut at the bisector differ from it by the polygons' facets.
    ref = to_trimesh(lattice_manifold(nodes, struts, radii, layout.R, N)).volume
    assert abs(check.volume / ref - 1) < 2e-3
    # Inside both tubes near a crossing the material is counted once, and the notch beside the crossing is empty.
    for node, other in ((0, 1), (1, 4)):
        da, db = (nodes[s] - nodes[node] for s in (1 - node, other + 1))
        da, db = da / np.linalg.norm(da), db / np.linalg.norm(db)
        mid = (da + db) / np.linalg.norm(da + db)
        tip = R_STRUT / np.sin(np.arccos(da @ db) / 2)  # where the bisector leaves both struts
        assert layout.R[node] < 0.8 * tip
        inside = nodes[node] + np.outer(np.linspace(0.85, 0.97, 3) * tip, mid)  # past the sphere, inside both struts
        notch = nodes[node] + np.outer([1.05, 1.5], tip * mid)  # between the two struts, past their crossing
        assert np.allclose(_winding(v, f, inside), 1.0, atol=1e-6)
        assert np.allclose(_winding(v, f, notch), 0.0, atol=1e-6)


def test_mirrored_frames_keep_every_pair_a_mirror_image_and_their_vertices_off_the_planes():
    nodes, struts, radii = _chain(26.0)
    layout = lattice_layout(nodes, struts, radii, True, 1.3)
    k = polygon_scale(N)
    _, ks = sphere_points(N)
    u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / layout.length[:, None]
    t, rho = end_rings(struts, k * radii, ks * layout.R, layout.length)
    clean = clean_nodes(len(nodes), struts, layout.labels, layout.length, u, t, rho, 0.02 * 2 * np.pi / N)
    cut = np.einsum("ij,ij->i", layout.M - nodes[struts[:, 0]], u)
    paired, partner = crossing_pairs(len(nodes), struts, layout.labels, layout.length, u, t, rho, k * radii, cut, 0.01, clean, -np.inf)
    assert paired[:2].all() and len(partner) == 4
    ang = 2 * np.pi * np.arange(N) / N
    F = strut_frames(u)
    circle = np.cos(ang)[None, :, None] * F[:, None, :, 0] + np.sin(ang)[None, :, None] * F[:, None, :, 1]
    out, unpaired = mirrored_circles(circle, u, struts, partner, t, rho)
    assert len(unpaired) == 0
    pairs = np.array([(*e, *o) for e, o in partner.items() if e < o])
    a, b = pairs[:, :2], pairs[:, 2:]
    w = outward(u, a) - outward(u, b)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    slot, _ = mirror_maps(N, a[:, 1] == b[:, 1])
    for i in range(len(pairs)):
        mirrored = out[a[i, 0]] - 2 * (out[a[i, 0]] @ w[i])[:, None] * w[i]
        assert np.allclose(out[b[i, 0]][slot[i]], mirrored, atol=1e-12)
        ring = t[a[i, 0], a[i, 1]] * outward(u, a[i : i + 1]) + rho[a[i, 0], a[i, 1]] * out[a[i, 0]]
        assert np.abs(ring @ w[i]).min() > NEAR_PLANE * rho[a[i, 0], a[i, 1]]
    # Every ring still turns positively about its strut, and is still a regular polygon of unit offsets.
    turn = np.einsum("kj,kj->k", np.cross(out[:, 0], out[:, 1]), u)
    assert (turn > 0).all() and np.allclose(np.linalg.norm(out, axis=2), 1.0)
    assert np.allclose(np.einsum("mkj,mj->mk", out, u), 0.0, atol=1e-12)


@pytest.mark.parametrize("spread", [20.0, 32.0, 38.75, 38.9])
def test_crossings_from_deep_to_barely_touching_holes_close_without_a_union(spread):
    """20 degrees overlaps deeply; at 38.75 the circles overlap by less than the polygons reach, at 38.9 they part by less than the margin."""
    nodes, struts, radii = _chain(spread)
    layout = lattice_layout(nodes, struts, radii, True, 1.3)
    v, f, info = stitched_lattice(nodes, struts, radii, layout, True, N)
    check, _ = shell_check(to_trimesh_of(v, f))
    assert check.ok, check
    ref = to_trimesh(lattice_manifold(nodes, struts, radii, layout.R, N)).volume
    assert abs(check.volume / ref - 1) < 2e-3
    assert info["union_hubs"] == 0 and info["paired_nodes"] == 2 and info["clean_nodes"] == len(nodes) - 2
