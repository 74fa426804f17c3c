"""What every shader reader shares: the material being read (Context), one node's inputs as constants or
images (Inputs: colours, numbers, Alpha, the shading normal), and the record of a shader that adds nothing.

An input an image drives reads as (the constant the image multiplies, its TextureRef); one that nothing
drives reads as (its value, NO_IMAGE), so that either goes into the core's record as it is.
"""

from dataclasses import replace
from typing import Callable, NamedTuple

from ...core.scene import MaterialRow, TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION
from .sockets import constant, linked_node, rgb, source
from .textures import texture_of

NO_IMAGE = MaterialRow().texture     # an image field that names no image
NO_ROW = MaterialRow().mix_with      # a mix_with that blends in no row
ZERO = (0.0, 0.0, 0.0)
# the parts of d / s / t a colour texture may colour, with their MaterialRow.texture_use bits
PARTS = (("diffuse", TEXTURE_DIFFUSE), ("specular", TEXTURE_SPECULAR), ("transmission", TEXTURE_TRANSMISSION))


class Context(NamedTuple):
    """Reading one material's shader nodes: its name (warnings name it), the warnings, the images read
    (a textures.Reading, or a dict by image), and the reader of any shader node (nodes.read_shader), which
    Mix and Add Shader call on their own inputs."""

    material: str
    warnings: list
    cache: object
    read: Callable

    def blank(self):
        """The record of a shader that reflects, transmits and emits nothing."""
        return MaterialRow(name=self.material, diffuse=ZERO, roughness=0.0)

    def shader(self, socket):
        """The record of the shader linked to a shader input (blank when none is)."""
        return self.read(linked_node(socket), self) if socket.is_linked else self.blank()

    def warn(self, text):
        self.warnings.append(f"Material '{self.material}': {text}")


def image(texture):
    """A TextureRef, or NO_IMAGE for None."""
    return NO_IMAGE if texture is None else texture


class Inputs:
    """The inputs of one shader node, read for the material of `context`."""

    def __init__(self, node, context):
        self.node, self.context = node, context

    def value(self, name, default=None):
        """Input `name`'s own value (a float or a tuple), warning when links drive it."""
        return constant(self.node, name, self.context.material, self.context.warnings, default)

    def texture(self, socket, programs=False):
        """The TextureRef of what drives `socket`, or NO_IMAGE (textures.texture_of names what it cannot
        read); `programs`: whether a shader program may compute it (a slot the kernels run them for)."""
        return image(texture_of(socket, self.context.material, self.context.warnings, self.context.cache,
                                programs))

    def color(self, name, programs=True):
        """(constant RGB, TextureRef or NO_IMAGE) of colour input `name`: white under a texture, which then
        gives the colour (`programs`: whether a shader program may compute it)."""
        socket = self.node.inputs.get(name)
        if socket is not None and socket.is_linked:
            texture = self.texture(socket, programs)
            if texture != NO_IMAGE:
                return (1.0, 1.0, 1.0), texture
            return rgb(socket.default_value), NO_IMAGE
        return rgb(self.value(name)), NO_IMAGE

    def emission(self, color_name, strength_name, default_strength):
        """(radiance constant RGB, TextureRef or NO_IMAGE) of an emission's Color x Strength: a shader
        program gives both when nodes drive the strength (the constant is then white)."""
        strength = self.node.inputs.get(strength_name)
        if strength is not None and strength.is_linked and source(strength)[0] is not None:
            from .textures import program_of
            found = program_of(self.node.inputs[color_name], self.context.material, self.context.warnings,
                               self.context.cache, times=strength)
            if found is not None:
                return (1.0, 1.0, 1.0), found
        glow, texture = self.color(color_name)
        k = float(self.value(strength_name, default_strength))
        return scale(glow, k), texture if k > 0.0 and any(glow) else NO_IMAGE

    def number(self, name, default, programs=True):
        """(constant value, TextureRef or NO_IMAGE) of number input `name`: an image that drives it gives
        the value (its luminance, as Blender turns a colour into a number), or a shader program does
        (`programs`)."""
        socket = self.node.inputs.get(name)
        if socket is not None and socket.is_linked and source(socket)[0] is not None:
            return float(socket.default_value), self.texture(socket, programs)
        return float(self.value(name, default)), NO_IMAGE

    def alpha(self):
        """(constant alpha, TextureRef or NO_IMAGE) of the Alpha input: an Image Texture's Alpha output gives
        the image's alpha channel, anything else texture_of reads its luminance."""
        socket = self.node.inputs.get("Alpha")
        if socket is None:
            return 1.0, NO_IMAGE
        if socket.is_linked:
            value, texture = self.number("Alpha", 1.0, programs=False)
            if texture != NO_IMAGE:
                return 1.0, texture
            return float(min(max(value, 0.0), 1.0)), NO_IMAGE
        return float(min(max(self.value("Alpha", 1.0), 0.0), 1.0)), NO_IMAGE

    def normal(self):
        """(TextureRef or NO_IMAGE, strength, bump distance) of what bends the Normal input: a tangent-space
        Normal Map node with an image (distance 0), or a Bump node whose Height an image or a shader program
        gives (the distance negative when inverted); a warning names what else drives it."""
        nothing = NO_IMAGE, 1.0, 0.0
        node, _ = source(self.node.inputs.get("Normal"))
        if node is None:
            return nothing
        if node.type == "BUMP":
            return Inputs(node, self.context)._bump()
        if node.type != "NORMAL_MAP":
            self.context.warn(f"the shading normal from a {node.bl_label} node is not evaluated; using the "
                              "surface's own normal")
            return nothing
        if node.space != "TANGENT":
            self.context.warn(f"a normal map in {node.space.title()} space is not supported (only Tangent "
                              "Space); using the surface's own normal")
            return nothing
        texture = self.texture(node.inputs.get("Color"))
        if texture == NO_IMAGE:
            return nothing
        if node.uv_map and texture.uv_layer and node.uv_map != texture.uv_layer:
            self.context.warn(f"the normal map's tangents follow UV map '{node.uv_map}' and its image reads "
                              f"'{texture.uv_layer}'; Photon Map uses '{texture.uv_layer}' for both")
        strength = float(Inputs(node, self.context).value("Strength", 1.0))
        return texture, strength, 0.0

    def _bump(self):
        """normal()'s reading of a Bump node (this node)."""
        nothing = NO_IMAGE, 1.0, 0.0
        bump = self.node
        if bump.inputs.get("Normal") is not None and bump.inputs["Normal"].is_linked:
            self.context.warn("the Bump node's own Normal input is not evaluated; it bumps the surface's normal")
        height = bump.inputs.get("Height")
        if height is None or not height.is_linked:
            return nothing                                  # a constant height bends nothing
        texture = self.texture(height, programs=True)
        if texture == NO_IMAGE:
            return nothing
        if texture.coordinates not in ("UV", "PROGRAM"):
            self.context.warn(f"a bump map at {texture.coordinates.title()} coordinates is not supported (only "
                              "UV maps); using the surface's own normal")
            return nothing
        strength = float(min(max(self.value("Strength", 1.0), 0.0), 1.0))
        distance = float(self.value("Distance", 1.0))
        if getattr(bump, "invert", False):
            distance = -distance
        if distance == 0.0 or strength == 0.0:
            return nothing
        return texture, strength, distance


def multiscatter(node):
    """Whether a shader's specular lobe is Blender's Multiscatter GGX (its default), which returns the light
    a single-scattering lobe loses; GGX (and Beckmann, Ashikhmin-Shirley, read as GGX) does not."""
    return getattr(node, "distribution", "MULTI_GGX") == "MULTI_GGX"


def scale(c, k):
    """Colour c times k."""
    return tuple(k * x for x in c)


def textured(row, texture, use):
    """The row coloured by `texture` in the parts (MaterialRow.texture_use bits) `use` that are not black."""
    if texture == NO_IMAGE:
        return row
    use = sum(bit for key, bit in PARTS if use & bit and any(getattr(row, key)))
    return replace(row, texture=texture, texture_use=use) if use else row
