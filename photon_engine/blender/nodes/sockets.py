"""A shader node's sockets as constants: an input's own value (with a warning when links drive it), the node
that feeds a socket, and a node tree's active output."""

from ..color_nodes import source

__all__ = ["constant", "rgb", "output_node", "linked_node", "source"]


def constant(node, name, material_name, warnings, default=None):
    """The constant value of input `name` of `node`, warning when it is driven by a link."""
    socket = node.inputs.get(name)
    if socket is None:
        return default
    if socket.is_linked:
        warnings.append(f"Material '{material_name}': the {node.name} input '{name}' is linked to other nodes, "
                        "which Photon Map does not evaluate; using the socket's own value")
    value = socket.default_value
    try:
        return tuple(value)
    except TypeError:
        return float(value)


def rgb(value):
    """The red, green and blue of a colour value, as floats."""
    return tuple(float(c) for c in value[:3])


def output_node(tree, output_type):
    """A tree's output node of `output_type` that Cycles renders (its active one), else its first; None."""
    outputs = [n for n in tree.nodes if n.type == output_type]
    for n in outputs:
        if getattr(n, "is_active_output", False) and getattr(n, "target", "ALL") in ("ALL", "CYCLES"):
            return n
    return outputs[0] if outputs else None


def linked_node(socket):
    """The node that feeds `socket` through any reroutes; None when nothing does."""
    return source(socket)[0]
