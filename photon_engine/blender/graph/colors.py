"""The colour nodes' instructions (core.surfaces.nodes_color): Mix, Color Ramp, curves, Separate and
Combine Color, Hue/Saturation/Value, Invert, Bright/Contrast, Gamma, RGB to BW, Blackbody, Wavelength."""
