"""Unit-cell templates and the lattice graph (thesis §3.9, §5.3.3); named truss so that cqcell.lattice stays the API function."""
