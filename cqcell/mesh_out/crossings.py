"""Crossing pairs in the printable mesh: two struts that cross outside their node sphere, joined without a boolean.

At a paired node (:func:`cqcell.truss.crossings.crossing_pairs`) two struts
of equal radius leave the sphere through overlapping holes. Their bisector
plane P bounds their union: each tube is kept on its own side of P, the
sphere outside both holes. When the second tube's polygon is the mirror
image of the first's across P, both tubes meet P in one polyline, so they
share its vertices and the surface closes without a boolean:

* a ring vertex on its strut's own side of P starts a generator of the tube;
* one on the far side lies inside the other tube, and its generator starts
  where it crosses P, as does the mirrored generator of the other tube;
* the two ring edges that cross P do so at the pair's two *cusps*, which the
  node's hull takes as points of both holes' rims.

Each tube is cut by P alone (the other tube lies wholly on the far side),
so the two clipped tubes and the hull meet only along shared edges, and the
surface is embedded whatever the polygons' size.

A strut has two ends, so the mirror conditions chain struts into paths and
cycles; the node that would close a cycle is left to the hub unions.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

#: A ring vertex this close to P (as a share of the ring radius) would leave slivers: its node is left to the unions.
NEAR_PLANE = 1e-3


def mirror_maps(n: int, reverse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index maps from one ring of a pair to its mirror image, for ``reverse`` (p,) bool.

    Returns
    -------
    slot : (p, n) int
        The mirror's slot of each ring vertex k.
    strip : (p, n) int
        For each strip q of the mirror (between its slots q and q + 1), the strip of the first ring it mirrors.
    """
    k = np.arange(n)
    slot = np.where(reverse[:, None], (-k) % n, k)
    strip = np.where(reverse[:, None], (-k - 1) % n, k)
    return slot, strip


def _reflect(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    return x - 2.0 * (x @ w)[..., None] * w


def outward(u: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(p, 3) unit directions leaving the node along strut ends ``ends`` (p, 2) of ``(strut, end)``."""
    return u[ends[:, 0]] * np.where(ends[:, 1] == 0, 1.0, -1.0)[:, None]


@dataclass(frozen=True)
class Planes:
    """Each pair once, with its bisector plane.

    Attributes
    ----------
    a, b : (p, 2) int
        The ``(strut, end)`` of the pair's two ends, ``a < b``.
    da : (p, 3) float
        Unit direction leaving the node along ``a``.
    w : (p, 3) float
        Unit normal of the bisector plane, towards ``a``'s side.
    reverse : (p,) bool
        The mirror reverses the ring's slot order (both ends are first ends, or both second).
    """

    a: np.ndarray
    b: np.ndarray
    da: np.ndarray
    w: np.ndarray
    reverse: np.ndarray


def pair_planes(u: np.ndarray, partner: dict[tuple[int, int], tuple[int, int]]) -> Planes:
    """The pairs of ``partner`` (``(strut, end) -> (strut, end)``, both ways) and their planes, for unit strut directions ``u`` (m, 3)."""
    rows = np.array([(*a, *b) for a, b in partner.items() if a < b], dtype=np.int64).reshape(-1, 4)
    a, b = rows[:, :2], rows[:, 2:]
    da = outward(u, a)
    w = da - outward(u, b)
    w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-300)
    return Planes(a, b, da, w, a[:, 1] == b[:, 1])


#: Turns of a chain's first ring tried, as shares of the ring's angular step, to keep ring vertices off the planes.
PHASES = 16


def mirrored_circles(
    circle: np.ndarray,
    u: np.ndarray,
    struts: np.ndarray,
    partner: dict[tuple[int, int], tuple[int, int]],
    t_end: np.ndarray,
    rho_end: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Ring frames with every pair's second ring the mirror of its first, and the nodes whose pairs close a cycle.

    Each chain of pairs starts from its first strut's frame, turned by the
    share of a ring step (of :data:`PHASES`) that keeps its rings' vertices
    furthest from the chain's bisector planes.

    Parameters
    ----------
    circle : (m, n, 3) float
        Unit ring offsets of each strut, turning positively about its direction.
    u : (m, 3) float
        Unit strut directions, first node to second.
    struts : (m, 2) int
    partner : dict
        ``(strut, end) -> (strut, end)`` for both ends of every pair.
    t_end, rho_end : (m, 2) float
        Axial distance and radius of each end ring.

    Returns
    -------
    circle : (m, n, 3) float
        A copy, mirrored along each chain of pairs from its first strut.
    unpaired : (c,) int
        Nodes whose pairs cannot all be kept: a chain would come back there to a strut it has set, or a ring
        vertex lies within :data:`NEAR_PLANE` of one of its planes however the chain turns.
    """
    out = circle.copy()
    pp = pair_planes(u, partner)
    if not len(pp.a):
        return out, np.zeros(0, np.int64)
    m, n = circle.shape[:2]
    slot, _ = mirror_maps(n, pp.reverse)
    links: dict[int, list[tuple[int, int]]] = {}
    for i, (sa, sb) in enumerate(zip(pp.a[:, 0].tolist(), pp.b[:, 0].tolist())):
        links.setdefault(sa, []).append((i, sb))
        links.setdefault(sb, []).append((i, sa))
    seen: dict[int, int] = {}  # strut -> the pair that set its frame (-1: a chain's first strut)
    chain = np.full(m, -1, dtype=np.int64)
    sense = np.ones(m)  # +1 or -1: how a turn of the chain's first ring turns this one, about its own direction
    cycles: list[int] = []
    for root in links:
        if root in seen:
            continue
        seen[root], chain[root] = -1, root
        queue = deque([root])
        while queue:
            s = queue.popleft()
            for i, other in links[s]:
                if i == seen[s]:
                    continue
                if other in seen:
                    if seen[other] != i and s < other:  # each closing pair is met from both of its struts
                        cycles.append(int(struts[pp.a[i, 0], pp.a[i, 1]]))
                    continue
                # The mirror is an involution and keeps the slot map, so either strut can be the first of the pair.
                out[other][slot[i]] = _reflect(out[s], pp.w[i])
                # A mirror turns a rotation about one axis into the opposite rotation about the mirrored axis.
                seen[other], chain[other], sense[other] = i, chain[root], -sense[s] if pp.reverse[i] else sense[s]
                queue.append(other)
    clear = _turn_chains(out, u, pp, chain, sense, t_end, rho_end)
    near = struts[pp.a[clear < NEAR_PLANE, 0], pp.a[clear < NEAR_PLANE, 1]]
    return out, np.unique(np.r_[np.array(cycles, dtype=np.int64), near])


def _turned(circle: np.ndarray, u: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """``circle`` (k, n, 3) turned about ``u`` (k, 3) by ``angle`` (k,) radians."""
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    return c * circle + s * np.cross(u[:, None, :], circle)


def _turn_chains(circle, u, pp: Planes, chain, sense, t_end, rho_end) -> np.ndarray:
    """Turn each chain of mirrored frames in place so that its rings' vertices lie furthest from its planes.

    Returns each pair's nearest ring vertex to its plane, over the ring radius, as turned: (p,) float.
    """
    n = circle.shape[1]
    s, e = pp.a[:, 0], pp.a[:, 1]
    axial = t_end[s, e] * np.einsum("pj,pj->p", pp.da, pp.w) / rho_end[s, e]
    steps = 2 * np.pi / n * np.arange(PHASES) / PHASES
    clear = np.empty((len(s), PHASES))
    for j, phi in enumerate(steps):
        ring = _turned(circle[s], u[s], sense[s] * phi)
        clear[:, j] = np.abs(axial[:, None] + np.einsum("pkj,pj->pk", ring, pp.w)).min(axis=1)
    roots, which = np.unique(chain[s], return_inverse=True)
    worst = np.full((len(roots), PHASES), np.inf)
    np.minimum.at(worst, which, clear)
    best = np.argmax(worst, axis=1)
    moved = np.flatnonzero(chain >= 0)
    angle = steps[best][np.searchsorted(roots, chain[moved])] * sense[moved]
    circle[moved] = _turned(circle[moved], u[moved], angle)
    return clear[np.arange(len(s)), best[which]]


@dataclass(frozen=True)
class PairedEnds:
    """Where the tubes of paired strut ends start, and the cusps of their holes.

    Attributes
    ----------
    points : (p, 3) float
        New vertices: the generators' starts on the bisector planes, and the cusps.
    start : (m, 2, n) int
        Per strut end and ring slot: the point where that generator starts, or -1 where it starts at its own ring vertex.
    extra : (m, 2, n) int
        Per strut end and strip k (between slots k and k + 1): the cusp on the strip's end, or -1.
    cusps : (c, 6) int
        Per pair: its node, its two cusps (into ``points``) and the ``(strut, end)`` of both ends, ``a`` then ``b``.
    """

    points: np.ndarray
    start: np.ndarray
    extra: np.ndarray
    cusps: np.ndarray


def paired_ends(
    nodes: np.ndarray,
    struts: np.ndarray,
    u: np.ndarray,
    t_end: np.ndarray,
    rho_end: np.ndarray,
    circle: np.ndarray,
    partner: dict[tuple[int, int], tuple[int, int]],
) -> PairedEnds:
    """Where each paired end's tube starts, given frames from :func:`mirrored_circles`.

    Parameters
    ----------
    nodes : (v, 3) float
    struts : (m, 2) int
    u : (m, 3) float
    t_end, rho_end : (m, 2) float
        Axial distance and radius of each end ring on its sphere.
    circle : (m, n, 3) float
        Mirrored ring frames.
    partner : dict
        ``(strut, end) -> (strut, end)`` for both ends of every pair.
    """
    m, n = circle.shape[:2]
    start = np.full((m, 2, n), -1, dtype=np.int64)
    extra = np.full((m, 2, n), -1, dtype=np.int64)
    pp = pair_planes(u, partner)
    a, b, da, w = pp.a, pp.b, pp.da, pp.w
    if not len(a):
        return PairedEnds(np.zeros((0, 3)), start, extra, np.zeros((0, 6), np.int64))
    centre = nodes[struts[a[:, 0], a[:, 1]]]
    ta, ra = t_end[a[:, 0], a[:, 1]], rho_end[a[:, 0], a[:, 1]]
    ring = ta[:, None, None] * da[:, None, :] + ra[:, None, None] * circle[a[:, 0]]  # (p, n, 3), from the centre
    side = np.einsum("pkj,pj->pk", ring, w)
    kept = side > 0
    turn = kept != np.roll(kept, -1, axis=1)  # strip k's ring edge crosses P
    # No vertex lies on P (mirrored_circles leaves such nodes out), so P crosses the convex ring twice or not at all.
    # With no crossing the polygons do not reach P, though the circles do: the two tubes lie on either side, apart.
    crossed = turn.any(axis=1)
    # Generators of a's dropped vertices start on P; the mirrored generators of b start there too.
    along = -side / np.einsum("pj,pj->p", da, w)[:, None]
    cross = centre[:, None, :] + ring + along[..., None] * da[:, None, :]
    nxt = np.roll(ring, -1, axis=1)
    nside = np.roll(side, -1, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(turn, side / (side - nside), 0.0)
    cusp = centre[:, None, :] + ring + lam[..., None] * (nxt - ring)
    drop = ~kept & crossed[:, None]
    points = np.vstack([cross[drop], cusp[turn]])
    ids = np.full((len(a), n), -1, dtype=np.int64)
    ids[drop] = np.arange(np.count_nonzero(drop))
    cids = np.full((len(a), n), -1, dtype=np.int64)
    cids[turn] = np.count_nonzero(drop) + np.arange(np.count_nonzero(turn))
    slot, strip = mirror_maps(n, pp.reverse)
    rows = np.arange(len(a))[:, None]
    g = np.flatnonzero(crossed)
    start[a[g, 0], a[g, 1]] = ids[g]
    extra[a[g, 0], a[g, 1]] = cids[g]
    sb = np.full((len(a), n), -1, dtype=np.int64)
    sb[rows, slot] = ids
    start[b[g, 0], b[g, 1]] = sb[g]
    extra[b[g, 0], b[g, 1]] = cids[rows, strip][g]
    two = np.sort(np.where(turn, cids, np.iinfo(np.int64).max), axis=1)[:, :2]
    cusps = np.column_stack([struts[a[:, 0], a[:, 1]], two, a, b])[g]
    return PairedEnds(points, start, extra, cusps)


def strip_faces(S: np.ndarray, E: np.ndarray, ex0: np.ndarray, ex1: np.ndarray) -> np.ndarray:
    """Triangles of tubes whose strips may carry a cusp at either end.

    Strip k of a tube runs from its start polyline (S[k], ex0[k] if any,
    S[k + 1]) to its end polyline (E[k], ex1[k] if any, E[k + 1]). It is a
    planar convex polygon: a flat strip of the prism cut by at most one
    plane at each end. It is split into a fan from S[k], in the winding of
    the plain tubes.

    Parameters
    ----------
    S, E : (t, n) int
        Vertex of each generator at the tube's start and end.
    ex0, ex1 : (t, n) int
        Cusp on each strip's start and end polyline, or -1.

    Returns
    -------
    (f, 3) int
    """
    S1, E1 = np.roll(S, -1, axis=1), np.roll(E, -1, axis=1)
    poly = np.stack([S, ex0, S1, E1, ex1, E], axis=2).reshape(-1, 6)  # winding S -> S1 -> E1 -> E
    valid = poly >= 0
    order = np.argsort(~valid, axis=1, kind="stable")  # present corners first, in order
    poly = np.take_along_axis(poly, order, axis=1)
    count = valid.sum(axis=1)
    tris = [np.column_stack([poly[:, 0], poly[:, i], poly[:, i + 1]])[count > i + 1] for i in range(1, 5)]
    return np.vstack(tris)
