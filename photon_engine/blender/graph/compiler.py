"""A shader node graph -> one shader program (core.surfaces.programs): the walk upstream from a socket, the
registers, constants, node groups, reroutes and muted nodes, and Blender's conversions between sockets.

Each node type's instructions come from its emitter (EMITTERS, filled by this package's modules: inputs,
converters, colors, noise, voronoi, patterns): a function
of (Compiler, node) that returns the node's outputs as Values, computing them from its inputs'
(Compiler.input). A node reached twice (two links from one output, or two outputs of one node) is emitted
once per group it sits in. A node without an emitter stops the compile with Unsupported, which names it.
"""

from typing import NamedTuple

import numpy as np

from ...core.surfaces import nodes_math as nm
from ...core.surfaces import programs as pg

FLOAT, VECTOR, RGBA = "FLOAT", "VECTOR", "RGBA"
WIDTH = {FLOAT: 1, VECTOR: 3, RGBA: 3}
# Socket types as values: a number, or three numbers (a colour's alpha is not carried through sockets)
KIND = {"VALUE": FLOAT, "INT": FLOAT, "BOOLEAN": FLOAT, "VECTOR": VECTOR, "RGBA": RGBA, "ROTATION": VECTOR}

EMITTERS = {}


def emitter(*node_classes):
    """Register the decorated function as the emitter of these node classes (Blender's bl_idname, such as
    "ShaderNodeMath")."""
    def register(function):
        for name in node_classes:
            EMITTERS[name] = function
        return function
    return register


class Unsupported(Exception):
    """A graph the program compiler cannot take; the message names the node and why."""


class Register(NamedTuple):
    """A register while the program is compiled: a constant's (space "c") or a computed value's ("t")."""

    space: str
    index: int

    def at(self, offset):
        return Register(self.space, self.index + offset)


class Value(NamedTuple):
    """A socket's value: its first register and its kind (FLOAT, VECTOR or RGBA)."""

    register: Register
    kind: str


class Program(NamedTuple):
    """A compiled program, before the scene's builder places it: its words (operands still naming images
    and attributes by their index in `images` / `attributes`, and registers final), its constants, the
    images (TextureRefs) its Image Texture nodes read, the attributes (names) it reads, and where in the
    words an image or attribute index is (patched as the builder registers them)."""

    words: np.ndarray
    constants: np.ndarray
    images: tuple
    attributes: tuple
    image_slots: tuple
    attribute_slots: tuple
    # what it computes, for compile_shared: ((input socket, number input it is multiplied by or None), ...)
    sources: tuple = ()

    def placed(self, image_indices, attribute_indices):
        """The words with the builder's indices of the images and attributes in their slots."""
        words = self.words.copy()
        for slot, which in self.image_slots:
            words[slot] = image_indices[which]
        for slot, which in self.attribute_slots:
            words[slot] = attribute_indices[which]
        return words


class _Image(NamedTuple):
    which: int


class _Attribute(NamedTuple):
    which: int


# a texture node's Texture Mapping (kept from Blender's older texture panel, and applied by Cycles) when it is
# left as Blender makes it
_IDENTITY_MAPPING = {"vector_type": "POINT", "translation": (0.0, 0.0, 0.0), "rotation": (0.0, 0.0, 0.0),
                     "scale": (1.0, 1.0, 1.0), "use_min": False, "use_max": False, "mapping_x": "X",
                     "mapping_y": "Y", "mapping_z": "Z"}


# Nodes whose Cycles definition changed between the Blenders Photon Map installs on: programs compute them as
# Blender 5.2's Cycles does, and each was compared with each Blender's own Cycles (./dev test-blender). In a
# Blender before the first version here its Cycles gives other values, by about what is said (Math: in
# its Power alone); a node read there is named in a warning. (Blackbody and Wavelength differ by 2e-4 relative in some Blenders, and
# Voronoi's Distance to Edge over octaves by 1.5e-4 before 5.0: too little to name. Voronoi's cells are
# hashed as each Blender's Cycles hashes them: graph/voronoi.py.)
CYCLES_CHANGED = {
    "ShaderNodeTexNoise": ((5, 1, 0), "by up to 2% (more octaves, distortion, far from the origin)", None),
    "ShaderNodeTexWave": ((5, 1, 0), "by up to 0.1% (the noise of its distortion)", None),
    "ShaderNodeTexMagic": ((5, 2, 0), "by up to 0.5% (its turbulence)", None),
    "ShaderNodeMath": ((5, 0, 0), "in its Power at some inputs", lambda node: node.operation == "POWER"),
    "ShaderNodeRGBToBW": ((5, 0, 0), "by about 0.4% (the colour configuration's luminance)", None),
}


def blender_version():
    """The running Blender's version (major, minor, patch)."""
    import bpy
    return tuple(bpy.app.version)


def linked(socket):
    """Whether an input socket takes a value from a link (a valid one, not muted)."""
    return any(link.is_valid and not getattr(link, "is_muted", False) for link in socket.links)


class Compiler:
    """Compiles the graph upstream of sockets of one material into a program."""

    def __init__(self, material, warnings, reading=None):
        self.material, self.warnings, self.reading = material, warnings, reading
        self.constants = []
        self.words = []
        self.temps = 0
        self.done = {}
        self.scope = ()              # the group nodes we are inside, outermost first
        self.trees = []              # the node trees entered (a group that nests itself is refused)
        self.images, self.attributes = [], []
        self.reached = None          # the output sockets upstream of the program's inputs (reach())

    def reach(self, *sockets):
        """Note the output sockets of the material's own tree upstream of input `sockets`: an output that is
        linked but leads elsewhere (a Noise's Color that feeds the base colour, while this program computes
        the roughness from its Fac) is not computed (needed()). A group's or a muted node's every input
        counts as upstream of its outputs."""
        reached, todo = set(), list(sockets)
        while todo:
            socket = todo.pop()
            for link in getattr(socket, "links", ()):
                if getattr(link, "is_muted", False) or link.from_socket.as_pointer() in reached:
                    continue
                reached.add(link.from_socket.as_pointer())
                todo.extend(link.from_node.inputs)
        self.reached = reached

    def needed(self, output):
        """Whether the program needs output socket `output` of a node: linked, and (for a node of the
        material's own tree) upstream of what the program computes."""
        if not output.is_linked:
            return False
        if self.reached is None or self.scope:
            return True
        return output.as_pointer() in self.reached

    # --- registers and instructions --------------------------------------------------------------------

    def constant(self, *values):
        """A register (the first of several) holding these constants."""
        at = Register("c", len(self.constants))
        self.constants.extend(float(v) for v in values)
        return at

    def temp(self, count=1):
        """Fresh registers for computed values (the first of `count`)."""
        at = Register("t", self.temps)
        self.temps += count
        return at

    def emit(self, op, *operands):
        """An instruction: opcode and operands (Registers, integers, image() or attribute() slots)."""
        self.words.extend((int(op), len(operands)))
        self.words.extend(operands)

    def image(self, texture):
        """An operand naming an image (a TextureRef) the program looks up."""
        self.images.append(texture)
        return _Image(len(self.images) - 1)

    def attribute(self, name):
        """An operand naming a corner attribute (by its name, as meshes.py reads it)."""
        if name not in self.attributes:
            self.attributes.append(name)
        return _Attribute(self.attributes.index(name))

    def warn(self, text):
        self.warnings.append(f"Material '{self.material}': {text}")

    # --- values of sockets -------------------------------------------------------------------------------

    def input(self, node, name, kind=None):
        """The Value of input `name` (a name or an index) of `node`, as `kind` (its own kind when None)."""
        socket = node.inputs[name] if not isinstance(name, str) else node.inputs.get(name)
        if socket is None:
            raise Unsupported(f"the {node.bl_label} node ('{node.name}') has no input '{name}' in this Blender")
        return self.socket(socket, kind)

    def socket(self, socket, kind=None):
        """The Value an input socket carries (its link's, or its own value), converted to `kind`."""
        own = KIND.get(socket.type, FLOAT)
        kind = kind or own
        found = self._linked(socket)
        if found is None:
            return self.convert(self._own(socket, own), kind)
        return self.convert(found, kind)

    def _own(self, socket, kind):
        value = getattr(socket, "default_value", 0.0)
        try:
            numbers = [float(x) for x in value][:3]
        except TypeError:
            numbers = [float(value)]
        if kind == FLOAT:
            return Value(self.constant(numbers[0]), FLOAT)
        numbers = (numbers + numbers[-1:] * 3)[:3] if len(numbers) < 3 else numbers
        return Value(self.constant(*numbers), kind)

    def _linked(self, socket):
        """The Value of what feeds an input socket (through reroutes, muted nodes and groups), or None."""
        scope = self.scope
        while True:
            links = [link for link in socket.links if link.is_valid and not getattr(link, "is_muted", False)]
            if not links:
                return None
            link = links[0]
            node, output = link.from_node, link.from_socket
            if node.type == "REROUTE":
                socket = node.inputs[0]
                continue
            if getattr(node, "mute", False):
                through = next((l.from_socket for l in node.internal_links if l.to_socket == output), None)
                if through is None:
                    return self._own(output, KIND.get(output.type, FLOAT))
                socket = through
                continue
            if node.type == "GROUP_INPUT":
                if not self.trees:
                    return None
                return self._group_input(output)
            return self.output(node, output)

    def output(self, node, output):
        """The Value of output socket `output` of `node`, emitting the node once per group scope."""
        key = (self.scope, node.name)
        if key not in self.done:
            if node.type == "GROUP":
                self.done[key] = self._group(node)
            else:
                emit = EMITTERS.get(node.bl_idname)
                if emit is None:
                    raise Unsupported(f"a {node.bl_label} node ('{node.name}')")
                self.done[key] = emit(self, node)
                changed = CYCLES_CHANGED.get(node.bl_idname)
                if changed is not None and blender_version() < changed[0] and (changed[2] is None
                                                                                or changed[2](node)):
                    since = ".".join(str(v) for v in changed[0][:2])
                    self.warn(f"the {node.bl_label} node ('{node.name}') is computed as Cycles computes it from "
                              f"Blender {since} on; this Blender's own Cycles differs, {changed[1]}")
        values = self.done[key]
        found = values.get(output.identifier, values.get(output.name))
        if found is None:
            raise Unsupported(f"the {output.name} output of a {node.bl_label} node ('{node.name}')")
        return found

    def texture_vector(self, node):
        """A texture node's Vector: its link's value, or (unlinked) the surface's Generated coordinates, as
        Cycles gives a texture node; zeros where the node's dimensions leave the Vector out (1D). A Texture
        Mapping that is not Blender's default is refused (Photon Map does not apply it)."""
        mapping = getattr(node, "texture_mapping", None)
        if mapping is not None:
            for name, default in _IDENTITY_MAPPING.items():
                value = getattr(mapping, name)
                if (tuple(value) if not isinstance(value, (str, bool)) else value) != default:
                    raise Unsupported(f"the {node.bl_label} node ('{node.name}') with a Texture Mapping "
                                      f"({name.replace('_', ' ')} changed)")
        socket = node.inputs.get("Vector")         # None where the node's dimensions leave it out
        if socket is None:
            return Value(self.constant(0.0, 0.0, 0.0), VECTOR)
        if linked(socket):
            return self.socket(socket, VECTOR)
        out = self.temp(3)
        self.emit(pg.OP_COORDINATES, pg.COORD_GENERATED, out)
        return Value(out, VECTOR)

    def convert(self, value, kind):
        """A Value as another kind, as Blender converts between sockets: a colour read as a number is its
        luminance, a vector its components' mean, a number read as three is three of itself."""
        if value.kind == kind or (value.kind != FLOAT and kind != FLOAT):
            return Value(value.register, kind)
        out = self.temp(WIDTH[kind])
        if kind == FLOAT:
            self.emit(nm.OP_TO_FLOAT, 0 if value.kind == RGBA else 1, value.register, out)
        else:
            self.emit(nm.OP_FROM_FLOAT, value.register, out)
        return Value(out, kind)

    # --- groups ------------------------------------------------------------------------------------------

    def _group(self, node):
        tree = node.node_tree
        if tree is None:
            raise Unsupported(f"the group node '{node.name}' has no node group")
        if any(tree == entered for entered, _ in self.trees):
            raise Unsupported(f"the node group '{tree.name}' nests itself (through '{node.name}')")
        outputs = [n for n in tree.nodes if n.type == "GROUP_OUTPUT"]
        active = next((n for n in outputs if getattr(n, "is_active_output", False)), outputs[0] if outputs else None)
        self.trees.append((tree, node))
        self.scope = self.scope + (node.name,)
        try:
            values = {}
            for socket in node.outputs:
                # (only what is used: a node the programs lack on an unused output refuses nothing)
                if socket.type == "SHADER" or not socket.is_linked:
                    continue
                inner = _matching(active.inputs, socket) if active is not None else None
                kind = KIND.get(socket.type, FLOAT)
                values[socket.identifier] = (self.socket(inner, kind) if inner is not None
                                             else Value(self.constant(*[0.0] * WIDTH[kind]), kind))
            return values
        finally:
            self.scope = self.scope[:-1]
            self.trees.pop()

    def _group_input(self, output):
        """The Value a Group Input node's output gives: the group node's input, read outside the group."""
        tree, node = self.trees[-1]
        outer = _matching(node.inputs, output)
        saved_scope, saved_trees = self.scope, self.trees
        self.scope, self.trees = self.scope[:-1], self.trees[:-1]
        try:
            kind = KIND.get(output.type, FLOAT)
            if outer is None:
                return Value(self.constant(*[0.0] * WIDTH[kind]), kind)
            return self.socket(outer, kind)
        finally:
            self.scope, self.trees = saved_scope, saved_trees

    # --- the program -------------------------------------------------------------------------------------

    def program(self, *values):
        """The Program whose outputs are `values` (each read as a colour; one to pg.OUTPUTS of them)."""
        if not 1 <= len(values) <= pg.OUTPUTS:
            raise ValueError(f"a program has 1 to {pg.OUTPUTS} outputs, not {len(values)}")
        outputs = [self.convert(value, RGBA).register for value in values]
        outputs += outputs[:1] * (pg.OUTPUTS - len(outputs))
        count = len(self.constants)
        if count + self.temps > pg.REGISTERS:
            raise Unsupported(f"a graph of more than {pg.REGISTERS} values")
        place = lambda r: r.index if r.space == "c" else count + r.index
        words, image_slots, attribute_slots = [], [], []
        for w in [0, count, 0] + outputs + self.words:
            if isinstance(w, Register):
                words.append(place(w))
            elif isinstance(w, _Image):
                image_slots.append((len(words), w.which))
                words.append(-1)
            elif isinstance(w, _Attribute):
                attribute_slots.append((len(words), w.which))
                words.append(-1)
            else:
                words.append(int(w))
        words[0] = len(words)
        return Program(np.array(words, np.int32), np.array(self.constants, np.float32), tuple(self.images),
                       tuple(self.attributes), tuple(image_slots), tuple(attribute_slots))


def _matching(sockets, socket):
    """The socket of `sockets` that stands for `socket` across a group's boundary: the one of the same
    identifier (two of a group's sockets may share a name), else of the same name."""
    return next((s for s in sockets if s.identifier == socket.identifier), None) or sockets.get(socket.name)


def compile_socket(socket, material, warnings, reading=None):
    """The Program that computes what feeds input `socket` of a material's shader (Unsupported: what stops
    it)."""
    return compile_shared(((socket, None),), material, warnings, reading)


def compile_product(color, strength, material, warnings, reading=None):
    """The Program of colour input `color` times number input `strength` (an emission's Color x Strength
    where nodes drive the strength)."""
    return compile_shared(((color, strength),), material, warnings, reading)


def compile_shared(sources, material, warnings, reading=None):
    """One Program whose outputs are what feeds each input of `sources` ((input socket, None or a number
    input it is multiplied by), one to pg.OUTPUTS of them; None: an output of zeros), in order: a node that
    several of them read is computed once."""
    from . import colors, converters, inputs, noise, patterns, voronoi  # noqa: F401  (emitters register)
    compiler = Compiler(material, warnings, reading)
    compiler.reach(*[s for source in sources if source is not None for s in source if s is not None])
    values = []
    for source in sources:
        if source is None:
            values.append(Value(compiler.constant(0.0, 0.0, 0.0), RGBA))
            continue
        socket, times = source
        if times is None:
            values.append(compiler.socket(socket))
            continue
        c, k = compiler.socket(socket, RGBA), compiler.socket(times, FLOAT)
        out = compiler.temp(3)
        for i in range(3):
            compiler.emit(nm.OP_MATH, nm.MATH.index("MULTIPLY"), 0, c.register.at(i), k.register, k.register, out.at(i))
        values.append(Value(out, RGBA))
    return compiler.program(*values)._replace(sources=tuple(sources))
