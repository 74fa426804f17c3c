"""Volume shader nodes -> one homogeneous medium's coefficients, as Cycles' volume closures add up: the
Principled Volume, Volume Scatter, Volume Absorption, Volume Coefficients and Emission nodes, through Mix
and Add Shaders (one reader per node type, VOLUME_READERS).

Each node gives closures: scattering sigma_s, absorption sigma_a and emitted radiance per unit of length
(RGB), and the anisotropy g of its Henyey-Greenstein phase function, each already multiplied by the weight
the Mix and Add Shaders above it give (a Mix Shader's factor clamped to [0, 1], its shaders weighted 1 - f
and f). The closures of one Volume output sum into one medium; the core holds one Henyey-Greenstein lobe
per medium, so several scattering closures share one g, their mean weighted by each one's scattering
(averaged over the channels).

A Density that a node graph gives (a Noise texture's cloud) is compiled into a shader program that the
renderer samples over the object the volume fills (core.media.baking): the medium's coefficients are
those at density 1, scaled point by point. One Density per volume varies; what a node graph gives any
other input (a colour, an anisotropy, a second closure's density), or a Density in the World's volume or
inside a surface, is taken as the socket's own value, and named in a warning. The formulas are those of Cycles'
kernel (svm/closure.h), as Blender 4.5 and later evaluate them (Blender 4.2's Principled Volume emits
without the weight of the Mix Shader above it; here the weight applies in every Blender).
"""

import math
from typing import NamedTuple

import numpy as np

from ..graph.colors import blackbody_color
from .sockets import source

# The Stefan-Boltzmann constant over pi, per square millimetre (as Cycles scales the Principled Volume's
# blackbody emission)
_BLACKBODY_SIGMA = 5.670373e-8 * 1e-6 / math.pi

# The phase functions that read the Anisotropy input (Cycles' Draine, as Henyey-Greenstein, reads g from it)
_ANISOTROPIC_PHASES = ("HENYEY_GREENSTEIN", "DRAINE")


class Closure(NamedTuple):
    """One volume closure, weighted: coefficients per unit of length (3,) float64, and its g."""

    scattering: np.ndarray
    absorption: np.ndarray
    emission: np.ndarray
    anisotropy: float = 0.0
    varies: bool = False        # its density is the volume's varying one


class Medium(NamedTuple):
    """The sum of a Volume output's closures: coefficients per unit of length (3,) float64 each, the one
    anisotropy of the medium's Henyey-Greenstein phase function, and the program (a TextureRef) of the
    density that scales the coefficients point by point (None: homogeneous)."""

    scattering: np.ndarray
    absorption: np.ndarray
    emission: np.ndarray
    anisotropy: float
    density: object = None


class _Context(NamedTuple):
    owner: str          # "Material 'Fog'" or "World 'World'", as warnings name it
    warnings: list
    name: str = ""      # the material's name, for its programs
    programs: bool = False      # whether a density may vary (a volume that fills a mesh)
    densities: list = None      # the density programs found: (TextureRef, the node's name)

    def warn(self, message):
        self.warnings.append(f"{self.owner}: {message}")


def read_volume(socket, owner, warnings, name="", programs=False):
    """The Medium of the closures that feed a Volume input `socket` (a Material or World Output's); None
    when no node feeds it. owner names the material or world in warnings; with `programs` (the volume of
    a mesh, bounded by it), a Density from nodes is compiled into the program of a varying density (name:
    the material's, for it)."""
    if source(socket)[0] is None:
        return None
    context = _Context(owner, warnings, name, programs, [])
    closures = _closures(socket, 1.0, context)
    medium = combined(closures)
    if context.densities:
        program, node_name = context.densities[0]
        others = [c for c in closures if not c.varies and np.any(np.r_[c.scattering, c.absorption] > 0.0)]
        if others:
            context.warn(f"its density from nodes (of '{node_name}') scales the whole volume, and so also the "
                         "closures whose density is constant")
        medium = medium._replace(density=program)
    return medium


def combined(closures):
    """The Medium of a list of Closures: their coefficients summed, their g weighted by their scattering."""
    zero = np.zeros(3)
    scattering = sum((c.scattering for c in closures), zero)
    absorption = sum((c.absorption for c in closures), zero)
    emission = sum((c.emission for c in closures), zero)
    shares = [max(float(np.mean(c.scattering)), 0.0) for c in closures]
    total = sum(shares)
    g = sum(share * c.anisotropy for share, c in zip(shares, closures)) / total if total > 0.0 else 0.0
    return Medium(scattering, absorption, emission, float(g))


def _closures(socket, weight, context):
    """The Closures of the shader node feeding `socket`, each times `weight`."""
    node, _ = source(socket)
    if node is None or weight == 0.0:
        return []
    reader = VOLUME_READERS.get(node.type)
    if reader is None:
        context.warn(f"its Volume reads a {node.bl_label} node ('{node.name}'), which is no volume shader "
                     "Photon Map reads; it adds nothing to the volume")
        return []
    return reader(node, weight, context)


def _value(node, name, context, default=0.0):
    """Input `name` of `node` as a constant: a float, or (3,) float64 for a colour or vector; the socket's
    own value, with a warning, when a node graph drives it; `default` when the node has no such input."""
    socket = node.inputs.get(name)
    if socket is None:
        return default
    value = socket.default_value
    value = np.array(value[:3], np.float64) if hasattr(value, "__len__") else float(value)
    if source(socket)[0] is not None:
        shown = ", ".join(f"{v:g}" for v in value) if isinstance(value, np.ndarray) else f"{value:g}"
        context.warn(f"the {name} of its {node.bl_label} node ('{node.name}') comes from a node graph; Photon "
                     f"Map takes it as constant, the socket's own value ({shown}): of a volume, only its "
                     "Density varies from point to point")
    return value


def _anisotropy(node, context):
    """The g of a Volume Scatter or Volume Coefficients node's phase function: its Anisotropy for
    Henyey-Greenstein (Blender before 4.3 has no other phase); any other phase is named in a warning and
    rendered as Henyey-Greenstein of the node's Anisotropy where that phase reads one, else 0."""
    phase = getattr(node, "phase", "HENYEY_GREENSTEIN")
    if phase != "HENYEY_GREENSTEIN":
        uses = phase in _ANISOTROPIC_PHASES
        label = phase.replace("_", "-" if phase == "FOURNIER_FORAND" else " ").title()
        context.warn(f"its {node.bl_label} node ('{node.name}') has the {label} phase function; Photon Map "
                     "renders Henyey-Greenstein only, here of "
                     + ("the node's Anisotropy" if uses else "anisotropy 0"))
        if not uses:
            return 0.0
    return _value(node, "Anisotropy", context)


def _density(node, weight, context):
    """(the weight times a node's Density, whether that is the varying density: weight alone)."""
    socket = node.inputs.get("Density")
    if socket is not None and source(socket)[0] is not None:
        if not context.programs:
            context.warn(f"the Density of its {node.bl_label} node ('{node.name}') comes from a node graph; a "
                         "density varies in Photon Map only inside a mesh whose volume it is (not in the "
                         "World's volume nor inside a surface), and is taken as the socket's own value "
                         f"({socket.default_value:g})")
        elif context.densities:
            context.warn(f"the Density of its {node.bl_label} node ('{node.name}') comes from a node graph, as "
                         f"that of '{context.densities[0][1]}' does; one density per volume varies in Photon "
                         f"Map, and this one is taken as the socket's own value ({socket.default_value:g})")
        else:
            from .textures import program_of
            said = []
            program = program_of(socket, context.name, said)
            context.warnings.extend(said)
            if program is not None:
                context.densities.append((program, node.name))
                return weight, True
            context.warn(f"the Density of its {node.bl_label} node ('{node.name}') comes from nodes Photon Map "
                         f"cannot compute; taken as the socket's own value ({socket.default_value:g})")
        return weight * max(float(socket.default_value), 0.0), False
    return weight * max(_value(node, "Density", context, 1.0), 0.0), False


def principled_volume(node, weight, context):
    d, varies = _density(node, weight, context)
    color = _value(node, "Color", context)
    absorption_color = np.sqrt(np.maximum(_value(node, "Absorption Color", context), 0.0))
    scattering = color * d
    absorption = np.maximum(1.0 - color, 0.0) * np.maximum(1.0 - absorption_color, 0.0) * d
    emission = np.zeros(3)
    strength = _value(node, "Emission Strength", context)
    if strength > 0.0:
        emission += strength * _value(node, "Emission Color", context) * weight
    intensity = _value(node, "Blackbody Intensity", context)
    if intensity > 0.0:
        kelvin = max(_value(node, "Temperature", context), 0.0)
        power = _BLACKBODY_SIGMA * ((1.0 - intensity) + intensity * kelvin ** 4)
        if power > 0.0:
            emission += _value(node, "Blackbody Tint", context) * power * blackbody_color(kelvin) * weight
    return [Closure(scattering, absorption, emission, _value(node, "Anisotropy", context), varies)]


def volume_scatter(node, weight, context):
    d, varies = _density(node, weight, context)
    scattering = _value(node, "Color", context) * d
    return [Closure(scattering, np.zeros(3), np.zeros(3), _anisotropy(node, context), varies)]


def volume_absorption(node, weight, context):
    d, varies = _density(node, weight, context)
    absorption = (1.0 - _value(node, "Color", context)) * d
    return [Closure(np.zeros(3), absorption, np.zeros(3), 0.0, varies)]


def volume_coefficients(node, weight, context):
    return [Closure(weight * _value(node, "Scatter Coefficients", context),
                    weight * _value(node, "Absorption Coefficients", context),
                    weight * _value(node, "Emission Coefficients", context), _anisotropy(node, context))]


def emission(node, weight, context):
    radiance = _value(node, "Color", context) * _value(node, "Strength", context, 1.0) * weight
    return [Closure(np.zeros(3), np.zeros(3), radiance)]


def mix_shader(node, weight, context):
    first, second = [s for s in node.inputs if s.type == "SHADER"][:2]
    factor = node.inputs[0]
    f = float(factor.default_value)
    if source(factor)[0] is not None:
        context.warn(f"the Factor of its Mix Shader ('{node.name}') in the Volume comes from a node graph; Photon "
                     f"Map mixes the volumes by the socket's own value ({f:g})")
    f = min(max(f, 0.0), 1.0)
    return _closures(first, weight * (1.0 - f), context) + _closures(second, weight * f, context)


def add_shader(node, weight, context):
    return [c for s in node.inputs if s.type == "SHADER" for c in _closures(s, weight, context)]


# node.type -> its reader: (node, weight, _Context) -> [Closure]
VOLUME_READERS = {
    "PRINCIPLED_VOLUME": principled_volume,
    "VOLUME_SCATTER": volume_scatter,
    "VOLUME_ABSORPTION": volume_absorption,
    "VOLUME_COEFFICIENTS": volume_coefficients,      # (Blender 4.5 and later)
    "EMISSION": emission,
    "MIX_SHADER": mix_shader,
    "ADD_SHADER": add_shader,
}
