"""The Voronoi texture's instructions (core.surfaces.nodes_voronoi)."""
