"""The pattern textures' instructions (core.surfaces.nodes_patterns): Checker, Gradient, Wave, Magic, Brick,
Gabor."""
