"""The Noise and White Noise textures' instructions (core.surfaces.nodes_noise)."""
