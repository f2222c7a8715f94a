"""Write the eight example surfaces of thesis chapter 4 as binary STL (same as ``cqcell examples --out DIR``).

Run: python examples/surfaces.py [DIR]   (default: out/examples)

The geometry lives in :mod:`cqcell.shapes`, whose docstring records every
choice the thesis text leaves open: the 120 degree crease of example 1, the
30 degree crease where the plane meets the quarter cylinder in examples 3
and 4, radius 1 for the hemisphere, a straight frustum for the conic, and
z = 0.0025 (x^2 - y^2) with square corners for the saddles. Triangles are laid
out as a CAD exporter would: two per plane, full-height strips on ruled
surfaces, a latitude/longitude or square grid where the surface is doubly
curved. Normals point to the side the thesis offsets to.
"""

from __future__ import annotations

import sys

from cqcell.shapes import write_examples

if __name__ == "__main__":
    for path in write_examples(sys.argv[1] if len(sys.argv) > 1 else "out/examples"):
        print(path)
