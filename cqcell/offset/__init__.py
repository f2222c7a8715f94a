"""Offsetting the surface mesh (thesis §3.7): the fast per-vertex method and the point-cloud method."""
