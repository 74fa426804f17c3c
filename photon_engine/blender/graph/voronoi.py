"""The Voronoi Texture node's instruction (core.surfaces.nodes_voronoi): its settings, its inputs as Cycles
reads them, and Generated coordinates where its Vector is not linked."""

from ...core.surfaces import nodes_voronoi as nv
from . import compiler
from .compiler import FLOAT, RGBA, VECTOR, Unsupported, Value, emitter

# the inputs in the instruction's order, with the value Cycles takes where a Blender lacks the input
# (Detail, Roughness and Lacunarity came with the fractal Voronoi of Blender 4.0)
_INPUTS = (("W", 0.0), ("Scale", 5.0), ("Detail", 0.0), ("Roughness", 0.5), ("Lacunarity", 2.0),
           ("Smoothness", 1.0), ("Exponent", 0.5), ("Randomness", 1.0))
_OUTPUTS = (("Distance", 0, FLOAT), ("Color", 1, RGBA), ("Position", 4, VECTOR), ("W", 7, FLOAT),
            ("Radius", 8, FLOAT))


def _socket(node, identifier):
    """The input of that identifier, available or not (by name, Blender finds available inputs only)."""
    return next((s for s in node.inputs if s.identifier == identifier), None)


@emitter("ShaderNodeTexVoronoi")
def voronoi(c, node):
    if node.feature not in nv.FEATURES or node.distance not in nv.METRICS:
        raise Unsupported(f"the Voronoi Texture node ('{node.name}') with feature {node.feature}, "
                          f"distance {node.distance}")
    dimensions = int(node.voronoi_dimensions[0])
    vector = c.texture_vector(node).register
    inputs = [c.socket(socket, FLOAT).register if socket is not None else c.constant(default)
              for socket, default in ((_socket(node, name), default) for name, default in _INPUTS)]
    out = c.temp(nv.OUTPUTS)
    # (Blender 5.0's Cycles hashes the cells' integer coordinates; before, their float32 bits)
    hashing = nv.INTEGER_CELLS if compiler.blender_version() >= (5, 0, 0) else nv.FLOAT_CELLS
    c.emit(nv.OP_VORONOI, dimensions, nv.FEATURES.index(node.feature), nv.METRICS.index(node.distance),
           int(bool(getattr(node, "normalize", False))), vector, *inputs, out, hashing)
    return {socket.identifier: Value(out.at(at), kind) for name, at, kind in _OUTPUTS
            for socket in node.outputs if socket.name == name}
