"""Surface input: STL reading, welding, topology, repair and sampling (thesis §3.1-3.2)."""
