"""Hexahedral and prism cells between the surface mesh and its offset layers (thesis §3.8).

Node order is VTK's: a hexahedron's base (0-3) turns, by the right-hand rule,
towards its top (4-7); a wedge's base (0-2) turns away from its top (3-5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(eq=False)
class Cells:
    """Layered cells.

    Attributes
    ----------
    points : (n (N + 1), 3) float
        Layer 0 (the surface mesh) first, then each offset layer; node i of
        layer k is ``points[k * n + i]``.
    hexes : (h, 8) int
    wedges : (w, 6) int
    hex_layer, wedge_layer : (h,), (w,) int
        0 for the layer on the surface.
    hex_partition, wedge_partition : (h,), (w,) int
    hex_element, wedge_element : (h,), (w,) int
        The surface quad or triangle each cell stands on.
    side : {1, -1}
        Offset side relative to the STL winding.
    """

    points: np.ndarray
    hexes: np.ndarray
    wedges: np.ndarray
    hex_layer: np.ndarray
    wedge_layer: np.ndarray
    hex_partition: np.ndarray
    wedge_partition: np.ndarray
    hex_element: np.ndarray
    wedge_element: np.ndarray
    side: int = 1

    @property
    def count(self) -> int:
        return len(self.hexes) + len(self.wedges)


def build_cells(
    base: np.ndarray,
    layers: list[np.ndarray],
    quads: np.ndarray,
    tris: np.ndarray,
    quad_partition: np.ndarray,
    tri_partition: np.ndarray,
    side: int = 1,
) -> Cells:
    """Stack cells on every surface element, one per layer.

    Parameters
    ----------
    base : (n, 3) float
        Surface mesh nodes.
    layers : list of (n, 3) float
        Offset nodes per layer.
    quads : (q, 4) int
    tris : (t, 3) int
        Counter-clockwise about the STL normal.
    side : {1, -1}
        +1 when the offset goes along the STL normal.

    Returns
    -------
    Cells
    """
    n = len(base)
    pts = np.vstack([base, *layers])
    q = quads if side == 1 else quads[:, ::-1]
    t = tris[:, ::-1] if side == 1 else tris
    hexes, wedges, hl, wl = [], [], [], []
    for k in range(len(layers)):
        lo, hi = k * n, (k + 1) * n
        hexes.append(np.hstack([q + lo, q + hi]))
        wedges.append(np.hstack([t + lo, t + hi]))
        hl.append(np.full(len(q), k))
        wl.append(np.full(len(t), k))
    nl = len(layers)
    return Cells(
        points=pts,
        hexes=np.vstack(hexes).reshape(-1, 8),
        wedges=np.vstack(wedges).reshape(-1, 6),
        hex_layer=np.concatenate(hl).astype(np.int64),
        wedge_layer=np.concatenate(wl).astype(np.int64),
        hex_partition=np.tile(quad_partition, nl),
        wedge_partition=np.tile(tri_partition, nl),
        hex_element=np.tile(np.arange(len(q)), nl),
        wedge_element=np.tile(np.arange(len(t)), nl),
        side=side,
    )
