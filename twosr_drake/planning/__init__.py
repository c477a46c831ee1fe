"""VMMP: Voronoi-assisted Motion and Morphology Planning (paper section 4)."""
