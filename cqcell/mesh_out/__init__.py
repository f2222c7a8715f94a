"""Mesh outputs: watertight STL (mesh engine), OBJ, VTU and FE input."""
