"""How close struts of neighbouring cells come: the diameter they allow, and the cells that crowd them.

Distorted cells (thinned layers, cells squeezed in tight concave regions)
can bring two struts that share no node almost into contact. One such pair
must not set the diameter of the whole lattice: cells that crowd their
struts closer than a usable diameter are left out instead, and only a
lattice that is crowded everywhere gets thinner struts.
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import InputError
from .graph import LatticeGraph

log = logging.getLogger(__name__)

NOMINAL = 0.12
"""Default strut diameter as a fraction of the cell size."""
THINNEST = 0.02
"""Fraction of the cell size under which struts would print as nothing."""
GAP = 0.9
"""Diameter as a fraction of the clearance: neighbouring struts keep a tenth of it free."""
CROWDED_SHARE = 0.10
"""Largest share of the surface elements left out to keep a diameter; beyond it the diameter shrinks."""
LEFT_OUT_SHARE = 0.5
"""Largest share of the surface elements left out because their struts meet; beyond it the run stops."""
FINEST_PRINT_MM = 0.05
"""Strut diameter in millimetres under which no printer makes a strut (LPBF and SLA print struts of 0.1-0.3 mm)."""
MM_PER = {"mm": 1.0, "inch": 25.4}


def clearance(nodes: np.ndarray, struts: np.ndarray, distances: tuple[np.ndarray, np.ndarray]) -> tuple[float, np.ndarray]:
    """Smallest distance between two struts that share no node: the largest diameter that keeps them apart.

    ``distances`` is :func:`~cqcell.truss.graph.struts_within` of the same struts.

    Returns
    -------
    distance : float
        ``inf`` when no two struts are near.
    where : (3,) float
        Midpoint of the closest pair's first strut.
    """
    pairs, d = distances
    if len(d) == 0:
        return float("inf"), nodes.mean(axis=0)
    k = int(np.argmin(d))
    a = struts[pairs[k, 0]]
    return float(d[k]), 0.5 * (nodes[a[0]] + nodes[a[1]])


def crowded_cells(
    g: LatticeGraph, n_elements: int, diameters: np.ndarray, distances: tuple[np.ndarray, np.ndarray], floor: float = 0.0
) -> tuple[float, np.ndarray]:
    """The largest of ``diameters`` that leaving out a few cells allows, and those cells.

    Parameters
    ----------
    g : LatticeGraph
    n_elements : int
        Surface elements (cells per layer) of the lattice.
    diameters : (k,) float
        Candidate strut diameters, largest first; struts closer than one of
        them to a strut they share no node with are crowded at it.
    distances : tuple
        :func:`~cqcell.truss.graph.struts_within` of ``g``, reaching at least the largest diameter.
    floor : float
        Struts closer than this (the thinnest strut that prints, :func:`default_candidates`'s last) can
        be kept apart by no diameter: their cells are left out whatever the share, unless that is more
        than :data:`LEFT_OUT_SHARE` of the elements.

    Returns
    -------
    diameter : float
        The first candidate whose crowded cells, beyond those at ``floor``, stand on at most
        :data:`CROWDED_SHARE` of the elements; NaN when none does.
    elements : (e,) int
        The surface elements whose cells hold a crowded strut (at ``floor`` only, when the diameter is NaN).
    """
    pairs, dist = distances
    always = g.elements_of(np.unique(pairs[dist < floor])) if floor > 0 else np.zeros(0, dtype=np.int64)
    if len(always) > LEFT_OUT_SHARE * n_elements:
        always = np.zeros(0, dtype=np.int64)  # crowded nearly everywhere: the cells are too large for the layer
    for d in diameters:
        elements = np.union1d(always, g.elements_of(np.unique(pairs[dist < d])))
        if len(elements) - len(always) <= CROWDED_SHARE * n_elements:
            return float(d), elements
    return float("nan"), always


def default_candidates(cell_size: float) -> np.ndarray:
    """(8,) float: the clearances a default diameter may ask for, from the nominal one down to the thinnest."""
    return np.linspace(NOMINAL, THINNEST, 8) * cell_size / GAP


def default_diameter(cell_size: float, spacing: float, at: str) -> float:
    """12 % of the cell size, or less where neighbouring struts would touch (with a warning).

    Parameters
    ----------
    cell_size : float
    spacing : float
        Clearance of the lattice (see :func:`clearance`).
    at : str
        Where the closest struts are, for the messages.
    """
    nominal = NOMINAL * cell_size
    if nominal < GAP * spacing:
        return nominal
    d = GAP * spacing
    if d < THINNEST * cell_size:
        # Struts this thin would print as nothing: say where the cells are too thin instead of building them.
        raise InputError(
            f"struts of neighbouring cells come within {spacing:.3g} of each other near {at}, where the layer is thinned, "
            f"so the largest strut that keeps them apart ({d:.3g}) is under 2 % of the cell size; use a smaller --cell-size"
        )
    log.warning(
        "the default strut diameter is %.4g, not 12 %% of the cell size (%.4g), so that neighbouring struts stay apart "
        "(the closest are %.4g apart near %s, where the layer is thin); give --strut-diameter to choose",
        d,
        nominal,
        spacing,
        at,
    )
    return d


def too_fine_advice(diameter: float, units: str) -> str | None:
    """A warning when struts of ``diameter`` (model units, written as ``units``) are too fine to print, else None.

    A mesh file carries no units: a model in metres or inches read as
    millimetres gives a lattice a printer leaves out ("print is empty").
    """
    mm = diameter * MM_PER[units]
    if mm >= FINEST_PRINT_MM:
        return None
    fixes = ["if the model is not in millimetres, scale it to millimetres before the run"]
    if units != "inch" and diameter * MM_PER["inch"] >= FINEST_PRINT_MM:
        fixes.append("give --units inch if it is in inches")
    return (
        f"the struts are {mm:.3g} mm thick in the written files (units {units}), finer than a printer makes "
        f"(about 0.1 mm); {', or '.join(fixes)}"
    )
