"""The pattern textures of shader programs (programs.py): Checker, Gradient, Wave, Magic, Brick and Gabor,
as Cycles evaluates them. Opcodes 270-299."""

from ..kernels.jit import compiled


@compiled()
def run(op, code, a, regs):
    pass
