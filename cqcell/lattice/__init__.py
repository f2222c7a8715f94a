"""Unit-cell templates and the lattice graph (thesis §3.9, §5.3.3)."""
