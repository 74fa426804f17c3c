"""The colour nodes of shader programs (programs.py): Mix (every data type and blend mode), Color Ramp,
the curves, Separate and Combine Color, Hue/Saturation/Value, Invert, Bright/Contrast, Gamma, RGB to BW,
Blackbody and Wavelength, as Cycles evaluates them. Opcodes 150-199."""

from ..kernels.jit import compiled


@compiled()
def run(op, code, a, regs):
    pass
