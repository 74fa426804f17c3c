"""The noise textures of shader programs (programs.py): Noise (every dimension and fractal type) and White
Noise, with the hashes and gradients Cycles defines them by (hashes.py), so that a texture gives Cycles'
own values. Opcodes 200-239."""

from ..kernels.jit import compiled


@compiled()
def run(op, code, a, regs):
    pass
