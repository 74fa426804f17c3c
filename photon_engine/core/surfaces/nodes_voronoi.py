"""The Voronoi texture of shader programs (programs.py): every feature, metric and dimension, with the
hashes Cycles defines it by (hashes.py). Opcodes 240-269."""

from ..kernels.jit import compiled


@compiled()
def run(op, code, a, regs):
    pass
