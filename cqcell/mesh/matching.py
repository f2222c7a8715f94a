"""The thesis's boundary matching between partitions (§3.6).

Each partition's grid puts its own points on a shared boundary line. The
points of the two sides are joined along the line, from its start corner to
its end corner:

* equal counts: corresponding points are averaged and the average is matched
  to the nearest sample on the line;
* unequal counts: the longer side's extra points are combined, in pairs, with
  the shorter side's points from the start of the line, so that the triangles
  this leaves sit near the corner; the remaining points are matched one to one.

Corners end every line and are already shared, so they are never moved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..surface.sampling import Samples
from ..surface.topology import Surface
from .overlay import SampleIndex


def combine_counts(n_long: int, n_short: int) -> list[int]:
    """How many points of the longer side go to each point of the shorter side.

    The thesis's rule: with 8 points against 6, the first two pairs of the
    longer side go to the first two points of the shorter side, and the rest
    match one to one (``[2, 2, 1, 1, 1, 1]``).

    Returns
    -------
    list of int
        ``n_short`` group sizes summing to ``n_long``.
    """
    if n_short == 0:
        return []
    sizes = [1] * n_short
    extra, k = n_long - n_short, 0
    while extra > 0:
        sizes[k] += 1
        extra -= 1
        k = (k + 1) % n_short
    return sizes


@dataclass(frozen=True, eq=False)
class BoundaryLines:
    """Partition boundary lines and the samples on them.

    Attributes
    ----------
    chains : list of (list of int, list of int)
        Surface vertices and edges of every line, corner to corner.
    parts : list of tuple
        The one or two partitions beside every line.
    param : dict
        Sample on a line (not a corner) -> (line, arc length from its start).
    line_samples : list of (k,) int
        Samples on every line, corners excluded.
    lines_of : dict
        Corner sample -> the lines it ends.
    """

    chains: list[tuple[list[int], list[int]]]
    parts: list[tuple[int, ...]]
    param: dict[int, tuple[int, float]]
    line_samples: list[np.ndarray]
    lines_of: dict[int, set[int]]

    def on_surface_boundary(self, a: int, b: int) -> bool:
        """Samples a and b lie on one boundary line of the surface itself."""
        la = {self.param[a][0]} if a in self.param else self.lines_of.get(a, set())
        lb = {self.param[b][0]} if b in self.param else self.lines_of.get(b, set())
        return any(len(self.parts[c]) == 1 for c in la & lb)

    @classmethod
    def of(cls, surface: Surface, labels: np.ndarray, chains, samples: Samples, index: SampleIndex) -> BoundaryLines:
        v = surface.vertices
        ef = surface.edge_faces
        param: dict[int, tuple[int, float]] = {}
        line_samples: list[np.ndarray] = []
        lines_of: dict[int, set[int]] = {}
        parts: list[tuple[int, ...]] = []
        for c, (cv, ce) in enumerate(chains):
            f = ef[ce[0]]
            parts.append(tuple(sorted({int(labels[x]) for x in f if x >= 0})))
            for end in (cv[0], cv[-1]):
                lines_of.setdefault(int(index.vertex[end]), set()).add(c)
            on: list[int] = []
            s0 = 0.0
            for k, ei in enumerate(ce):
                a = cv[k]
                inner = index.edge_order[index.edge_start[ei] : index.edge_start[ei + 1]]
                for x in inner.tolist():
                    param[x] = (c, s0 + float(np.linalg.norm(samples.points[x] - v[a])))
                    on.append(x)
                s0 += float(np.linalg.norm(v[cv[k + 1]] - v[a]))
                if k + 1 < len(ce):
                    x = int(index.vertex[cv[k + 1]])
                    param[x] = (c, s0)
                    on.append(x)
            line_samples.append(np.array(on, dtype=np.int64))
        return cls(chains, parts, param, line_samples, lines_of)


def match_boundaries(
    lines: BoundaryLines,
    samples: Samples,
    elements: list[tuple[int, np.ndarray, np.ndarray]],
) -> tuple[dict[tuple[int, int], int], dict[str, int]]:
    """Join the partitions' boundary points line by line.

    Parameters
    ----------
    lines : BoundaryLines
    samples : Samples
    elements : list of (partition, quads (q, 4), tris (t, 3))
        Every partition's elements as sample indices.

    Returns
    -------
    mapping : dict
        (partition, sample) -> the sample it becomes (only moved ones). Keyed
        by partition because both sides may have matched one sample at
        different places in their order along the line.
    counts : dict
        Lines matched with equal and unequal counts, and points combined.
    """
    on_line: dict[tuple[int, int], set[int]] = {}
    for p, q, t in elements:
        for x in np.unique(np.concatenate([q.ravel(), t.ravel()])).tolist():
            if x in lines.param:
                c = lines.param[x][0]
                if p in lines.parts[c]:
                    on_line.setdefault((c, p), set()).add(x)
    mapping: dict[tuple[int, int], int] = {}
    counts = {"lines_equal": 0, "lines_unequal": 0, "points_combined": 0}
    pts = samples.points
    for c, pp in enumerate(lines.parts):
        if len(pp) != 2:
            continue
        a = sorted(on_line.get((c, pp[0]), ()), key=lambda x: lines.param[x][1])
        b = sorted(on_line.get((c, pp[1]), ()), key=lambda x: lines.param[x][1])
        if not a or not b:
            continue
        (pl, long_), (ps, short) = ((pp[0], a), (pp[1], b)) if len(a) >= len(b) else ((pp[1], b), (pp[0], a))
        counts["lines_equal" if len(a) == len(b) else "lines_unequal"] += 1
        cand = lines.line_samples[c]
        start = 0
        for s_pt, size in zip(short, combine_counts(len(long_), len(short))):
            group = [(pl, x) for x in long_[start : start + size]] + [(ps, s_pt)]
            start += size
            counts["points_combined"] += size - 1
            centre = pts[[x for _, x in group]].mean(axis=0)
            new = int(cand[np.argmin(np.linalg.norm(pts[cand] - centre, axis=1))])
            for key in group:
                if key[1] != new:
                    mapping[key] = new
    return mapping, counts


def zip_cracks(
    quads: list[list[int]],
    tris: list[list[int]],
    qpart: list[int],
    tpart: list[int],
    on_surface_boundary: Callable[[int, int], bool],
) -> tuple[dict[int, int], int]:
    """Close the cracks left between partitions by the same combining rule.

    Near corners a partition's elements may reach a boundary line through
    other points than its neighbour's. Every such crack is a cycle of edges
    used by one element each, made of two paths, one per partition, between
    two shared nodes. The inner points of the longer path are combined with
    those of the shorter one from the start (:func:`combine_counts`); a path
    without inner points takes the other's to its nearer end.

    Parameters
    ----------
    quads, tris : lists of node lists
    qpart, tpart : lists of int
        Partition of every element.
    on_surface_boundary : callable
        ``(a, b) -> bool``: the edge between nodes a and b runs along the
        surface's own boundary (so it is used once and is not a crack).

    Returns
    -------
    mapping : dict
        Node -> the node it merges into.
    cracks : int
        Cracks closed.
    """
    use: dict[tuple[int, int], list[int]] = {}
    for el, p in list(zip(quads, qpart)) + list(zip(tris, tpart)):
        for k in range(len(el)):
            a, b = el[k], el[(k + 1) % len(el)]
            use.setdefault((min(a, b), max(a, b)), []).append(p)
    open_e = {e: ps[0] for e, ps in use.items() if len(ps) == 1 and not on_surface_boundary(*e)}
    adj: dict[int, list[tuple[int, int]]] = {}
    for (a, b), p in open_e.items():
        adj.setdefault(a, []).append((b, p))
        adj.setdefault(b, []).append((a, p))
    mapping: dict[int, int] = {}
    seen: set[int] = set()
    cracks = 0
    for start in sorted(adj):
        if start in seen or len(adj[start]) != 2 or adj[start][0][1] == adj[start][1][1]:
            continue
        # Walk the cycle from a junction (a node whose two open edges belong to different partitions).
        cycle, prev, cur = [start], None, start
        ok = True
        while True:
            nxt = [(w, p) for w, p in adj[cur] if w != prev] if prev is not None else adj[cur][:1]
            if len(adj[cur]) != 2 or not nxt:
                ok = False
                break
            prev, cur = cur, nxt[0][0]
            if cur == start:
                break
            cycle.append(cur)
            if len(cycle) > len(adj):
                ok = False
                break
        seen.update(cycle)
        if not ok:
            continue
        part_of = [open_e[(min(a, b), max(a, b))] for a, b in zip(cycle, cycle[1:] + cycle[:1])]
        junctions = [k for k in range(len(cycle)) if part_of[k] != part_of[k - 1]]
        if len(junctions) != 2:
            continue
        j0, j1 = junctions
        path_a = cycle[j0 : j1 + 1]
        path_b = (cycle[j1:] + cycle[: j0 + 1])[::-1]
        inner_a, inner_b = path_a[1:-1], path_b[1:-1]
        long_, short = (inner_a, inner_b) if len(inner_a) >= len(inner_b) else (inner_b, inner_a)
        if not short:
            half = (len(long_) + 1) // 2
            for k, x in enumerate(long_):
                mapping[x] = path_a[0] if k < half else path_a[-1]
        else:
            k = 0
            for s_pt, size in zip(short, combine_counts(len(long_), len(short))):
                for x in long_[k : k + size]:
                    mapping[x] = s_pt
                k += size
        cracks += 1
    return mapping, cracks
