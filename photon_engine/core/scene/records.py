"""The core scene: immutable records of geometry, materials, lights, camera and settings, and validate().

Everything here is plain data in world space (rebased near the origin by the
exporter) and in Blender's units: light power in watts, sun strength in W/m^2,
emission and background as radiance. `validate()` repairs what can be repaired,
drops what cannot, and says what it did in warnings that name the object.
"""

import math
from dataclasses import dataclass, field, fields, replace
from functools import cached_property

import numpy as np

from .media import DensityGrid, Media, media_from, validate_media
from .objects import ATTRIBUTE_CORNERS, ObjectInfo, moved_table, object_table
from .textures import Textures

__all__ = ["SceneError", "SettingsError", "Materials", "MaterialRow", "TEXTURE_DIFFUSE", "TEXTURE_SPECULAR",
           "TEXTURE_TRANSMISSION", "IDENTITY_UV_MAP", "default_material", "PointLight", "SpotLight", "SunLight",
           "AreaLight", "LightRecord", "LIGHT_TYPES", "Environment", "Camera", "Settings", "MAX_GATHER", "Scene", "empty_scene",
           "DEGENERATE_AREA_RATIO", "validate", "SceneBuilder", "shifted", "Textures", "Instances"]


class SceneError(ValueError):
    """A scene that cannot be rendered at all; the message is for the user."""


class SettingsError(ValueError):
    """Render settings that make no sense; the message is for the user."""


# --- materials -----------------------------------------------------------------

@dataclass(frozen=True)
class Materials:
    """The material table, one row per material; triangles index it (core/materials.py uses it).

    `diffuse`, `specular`, `transmission` are the article's d, s, t per RGB
    channel with d + s + t <= 1; `coat` is the share of the surface under a
    dielectric specular layer of index `coat_ior` (its Fresnel reflection is
    taken from the diffuse part); `ior` is the glass's index; `emission` is
    emitted radiance [W/(sr m^2)].
    """

    names: tuple
    diffuse: np.ndarray       # (m, 3) float32
    specular: np.ndarray      # (m, 3) float32
    transmission: np.ndarray  # (m, 3) float32
    emission: np.ndarray      # (m, 3) float32
    ior: np.ndarray           # (m,) float32
    roughness: np.ndarray     # (m,) float32
    coat: np.ndarray          # (m,) float32, 0..1
    coat_ior: np.ndarray      # (m,) float32
    # A colour texture: the image (into Scene.textures; -1 none) whose colour multiplies the parts that
    # texture_use names (bits TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION), at the texture
    # coordinates uv_map (6,) makes of the triangles' UVs: (a u + b v + c, d u + e v + f).
    texture: np.ndarray = None      # (m,) int32
    texture_use: np.ndarray = None  # (m,) int32
    uv_map: np.ndarray = None       # (m, 6) float32
    # A tangent-space normal map: the image (-1 none) whose colour c gives the shading normal
    # (2 c - 1 along the UVs' tangent, bitangent and the interpolated normal), blended in by its strength,
    # at the texture coordinates normal_uv_map makes of the triangles' UVs.
    normal_texture: np.ndarray = None   # (m,) int32
    normal_strength: np.ndarray = None  # (m,) float32
    normal_uv_map: np.ndarray = None    # (m, 6) float32
    # Where bump_distance is not 0, the normal texture is a height map instead, bumped as Blender's Bump node
    # does: the normal tilts against the height's surface gradient times this distance (scene units; the
    # Bump node's Distance, negative when inverted), blended in by normal_strength.
    bump_distance: np.ndarray = None    # (m,) float32
    # A roughness texture: the image (-1 none) whose luminance is the specular lobes' roughness.
    roughness_texture: np.ndarray = None  # (m,) int32
    roughness_uv_map: np.ndarray = None   # (m, 6) float32
    # A blend of two rows by a texture: where mix_with is a row's index, a hit takes that row in place of
    # its own (its colours, textures, coat, roughness, IOR, shading normal and emission) with probability
    # w, the luminance of image mix_texture at the coordinates mix_uv_map makes, so that in expectation the
    # surface is (1 - w) of one and w of the other (Principled's Metallic or Transmission from a texture, a
    # Mix Shader whose factor a texture gives). Lights are built from the first row's emission.
    mix_with: np.ndarray = None      # (m,) int32, -1 none
    mix_texture: np.ndarray = None   # (m,) int32
    mix_uv_map: np.ndarray = None    # (m, 6) float32
    # Alpha: the share of the surface that is there at all (Principled's Alpha). A hit is opaque with
    # probability alpha (times image alpha_texture's luminance at the coordinates alpha_uv_map makes, when
    # there is one) and rays of every kind go straight on through it otherwise; the choice is a hash of the
    # hit, so that camera rays, shadow rays and photons see the same holes.
    alpha: np.ndarray = None           # (m,) float32, 0..1
    alpha_texture: np.ndarray = None   # (m,) int32, -1 none
    alpha_uv_map: np.ndarray = None    # (m, 6) float32
    # An emission texture: the image (-1 none) whose colour multiplies `emission` (a radiance: not clamped),
    # at the coordinates emission_uv_map makes, for the camera and for the light the surface sends.
    emission_texture: np.ndarray = None   # (m,) int32
    emission_uv_map: np.ndarray = None    # (m, 6) float32
    # 1 where the rough specular lobe returns the light its single scattering loses (Blender's Multiscatter
    # GGX, materials.multiscatter_gain); 0 for plain GGX, the core's own model.
    multiscatter: np.ndarray = None       # (m,) float32
    # A shader program (an index into Scene.textures, -1 none) whose outputs are, in order, what the programs
    # of the colour, roughness and normal (a bump's height) textures give, computed at once: where those
    # share nodes (one Noise feeding the colour and the roughness) a hit computes them once.
    program: np.ndarray = None            # (m,) int32

    def __post_init__(self):
        # a table made without some columns holds the rows' defaults in them
        m = len(self.names)
        for name, (dtype, width) in _COLUMNS.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, _column([MaterialRow()] * m, name, dtype, width))

    @staticmethod
    def build(rows):
        """The table of a list of MaterialRow records, one row each."""
        for row in rows:
            if not isinstance(row, MaterialRow):
                raise TypeError(f"Materials.build takes MaterialRow records, not {type(row).__name__}")
        columns = {name: _column(rows, name, dtype, width) for name, (dtype, width) in _COLUMNS.items()}
        return Materials(names=tuple(row.name for row in rows), **columns)

    @property
    def textured(self):
        """Whether any material reads a texture (and so the triangles' texture coordinates)."""
        return bool(np.any(self.texture >= 0) or np.any(self.normal_texture >= 0)
                    or np.any(self.roughness_texture >= 0) or np.any(self.mix_texture >= 0)
                    or np.any(self.alpha_texture >= 0) or np.any(self.emission_texture >= 0))

    @cached_property
    def cut_out(self):
        """Per material: can rays pass through it (an alpha below 1, or an alpha texture)?"""
        return (self.alpha < 1.0) | (self.alpha_texture >= 0)

    @cached_property
    def has_specular(self):
        """Per material: can it reflect or refract specularly (focus light into caustics)?"""
        own = np.any(self.specular > 0.0, axis=1) | np.any(self.transmission > 0.0, axis=1) | (self.coat > 0.0)
        mixed = self.mix_with >= 0
        own[mixed] |= own[self.mix_with[mixed]]
        return own

    def __len__(self):
        return len(self.names)

    # (3, m) copies that batches gather columns from (core code is structure-of-arrays)
    @cached_property
    def diffuse_t(self):
        return np.ascontiguousarray(self.diffuse.T)

    @cached_property
    def specular_t(self):
        return np.ascontiguousarray(self.specular.T)

    @cached_property
    def transmission_t(self):
        return np.ascontiguousarray(self.transmission.T)

    @cached_property
    def emission_t(self):
        return np.ascontiguousarray(self.emission.T)


# Material.texture_use bits: which of d, s, t the material's texture colours.
TEXTURE_DIFFUSE, TEXTURE_SPECULAR, TEXTURE_TRANSMISSION = 1, 2, 4
IDENTITY_UV_MAP = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass(frozen=True, eq=False)     # (no ==: a field may hold an array, which has no single truth)
class MaterialRow:
    """One material: a row of Materials, whose fields (there as columns) it names; each default is stated
    here alone, and a field it does not have is an error. The defaults are Cycles' default grey diffuse.

    Images (texture, normal_texture, roughness_texture, alpha_texture, emission_texture, mix_texture) are
    indices into the scene's textures, -1 for none, and mix_with the index of the row blended in; while an
    exporter reads a material it may hold its own reference to the image (or the row) there, and puts the
    index in its place when it registers it (SceneBuilder.texture, SceneBuilder.material).
    """

    name: str = "Default"
    diffuse: tuple = (0.8, 0.8, 0.8)
    specular: tuple = (0.0, 0.0, 0.0)
    transmission: tuple = (0.0, 0.0, 0.0)
    emission: tuple = (0.0, 0.0, 0.0)
    ior: float = 1.5
    roughness: float = 0.5
    coat: float = 0.0
    coat_ior: float = 1.5
    texture: int = -1
    texture_use: int = 0
    uv_map: tuple = IDENTITY_UV_MAP
    normal_texture: int = -1
    normal_strength: float = 1.0
    normal_uv_map: tuple = IDENTITY_UV_MAP
    bump_distance: float = 0.0
    roughness_texture: int = -1
    roughness_uv_map: tuple = IDENTITY_UV_MAP
    mix_with: int = -1
    mix_texture: int = -1
    mix_uv_map: tuple = IDENTITY_UV_MAP
    alpha: float = 1.0
    alpha_texture: int = -1
    alpha_uv_map: tuple = IDENTITY_UV_MAP
    emission_texture: int = -1
    emission_uv_map: tuple = IDENTITY_UV_MAP
    multiscatter: bool = False
    program: int = -1


# Materials' columns: (dtype, values per row; 0 for one value)
_COLUMNS = dict(
    diffuse=(np.float32, 3), specular=(np.float32, 3), transmission=(np.float32, 3), emission=(np.float32, 3),
    ior=(np.float32, 0), roughness=(np.float32, 0), coat=(np.float32, 0), coat_ior=(np.float32, 0),
    texture=(np.int32, 0), texture_use=(np.int32, 0), uv_map=(np.float32, 6),
    normal_texture=(np.int32, 0), normal_strength=(np.float32, 0), normal_uv_map=(np.float32, 6),
    bump_distance=(np.float32, 0), mix_with=(np.int32, 0), mix_texture=(np.int32, 0), mix_uv_map=(np.float32, 6),
    alpha=(np.float32, 0), alpha_texture=(np.int32, 0), alpha_uv_map=(np.float32, 6),
    emission_texture=(np.int32, 0), emission_uv_map=(np.float32, 6), multiscatter=(np.float32, 0),
    roughness_texture=(np.int32, 0), roughness_uv_map=(np.float32, 6), program=(np.int32, 0))


def _column(rows, name, dtype, width):
    """Field `name` of every row as one array: (m,) or (m, width)."""
    values = [getattr(row, name) for row in rows]
    if name == "multiscatter":
        values = [float(bool(v)) for v in values]
    return np.array(values, dtype).reshape((len(rows), width) if width else (len(rows),))


def default_material(name="Default"):
    """What a surface without a material is: Cycles' default grey diffuse."""
    return MaterialRow(name=name)


# --- lights ----------------------------------------------------------------------
# Power and strength are Blender's (colour x energy x 2^exposure already applied);
# each light type's module in core/lights/ turns them into intensity and radiance.

def _zero(axis, vector):
    """A light's warning when its `axis` vector is zero, else None."""
    if np.linalg.norm(np.asarray(vector, dtype=np.float64)) > 0.0:
        return None
    return f"its {axis} is the zero vector (an object scaled to nothing?)"


class LightRecord:
    """What validation and rebasing ask of every light record (a light type's record subclasses it; its
    runtime light registers for it in core/lights/)."""

    @property
    def emitted(self):
        """(3,) what the light emits: its power [W] (a sun's irradiance)."""
        return self.power

    def problem(self):
        """Why the light cannot be rendered (the warning's words), or None."""
        return None

    def repaired(self):
        """The record with what can be mended mended (a negative radius made 0)."""
        return self

    def moved(self, origin):
        """The record moved by -origin (3,) float64; directions are unchanged."""
        return self


class _RoundRecord(LightRecord):
    """A point or spot light's record: a position and a radius."""

    def repaired(self):
        return replace(self, radius=0.0) if self.radius < 0.0 else self

    def moved(self, origin):
        return replace(self, position=np.asarray(self.position, np.float64) - origin)


@dataclass(frozen=True)
class PointLight(_RoundRecord):
    name: str
    position: np.ndarray   # (3,)
    power: np.ndarray      # (3,) W
    radius: float = 0.0    # the emitter's radius; 0 is a true point
    soft_falloff: bool = True     # Blender's default: a disk facing each point, rather than a sphere
    camera_visible: bool = False  # seen by camera rays (Blender's Ray Visibility > Camera)


@dataclass(frozen=True)
class SpotLight(_RoundRecord):
    name: str
    position: np.ndarray   # (3,)
    power: np.ndarray      # (3,) W, the power the light would have without its cone
    direction: np.ndarray  # (3,) unit, the way the light shines (the object's -Z)
    spot_size: float       # full cone angle [rad]
    spot_blend: float      # 0..1, the share of the cone over which the edge fades
    radius: float = 0.0
    soft_falloff: bool = True
    camera_visible: bool = False
    # world -> light-local linear map (the inverse of the object's rotation and
    # scale); a non-uniformly scaled spot has an elliptical cone. None: a round
    # cone around `direction`.
    local_from_world: np.ndarray = None

    def problem(self):
        zero = _zero("direction", self.direction)
        if zero:
            return zero
        if self.local_from_world is not None:
            m = np.asarray(self.local_from_world, dtype=np.float64)
            if not (np.linalg.svd(m, compute_uv=False).min() > 1e-12 * np.abs(m).max()):
                return "the spot's transform is flat (scaled to nothing along an axis)"
        if not self.spot_size > 0.0:
            return "spot cone of zero angle"
        return None


@dataclass(frozen=True)
class SunLight(LightRecord):
    name: str
    direction: np.ndarray   # (3,) unit, the way the light travels (the object's -Z)
    irradiance: np.ndarray  # (3,) W/m^2 on a surface facing the sun
    angle: float = 0.0      # angular diameter [rad]
    camera_visible: bool = False  # its disc seen by camera rays too (a Sky Texture's sun), not only in mirrors

    @property
    def emitted(self):
        return self.irradiance

    def problem(self):
        return _zero("direction", self.direction)


@dataclass(frozen=True)
class AreaLight(LightRecord):
    name: str
    center: np.ndarray   # (3,)
    half_u: np.ndarray   # (3,) half the extent along the light's local X
    half_v: np.ndarray   # (3,) half the extent along the light's local Y
    normal: np.ndarray   # (3,) unit, the side that emits (the object's -Z)
    power: np.ndarray    # (3,) W, emitted one-sided
    shape: str = "RECTANGLE"  # RECTANGLE (square too) or ELLIPSE (disk too)
    spread: float = np.pi     # Blender's spread angle [rad]; pi is Lambertian
    camera_visible: bool = False

    @property
    def area(self):
        cross = np.linalg.norm(np.cross(self.half_u, self.half_v))
        return float(4.0 * cross if self.shape == "RECTANGLE" else np.pi * cross)

    def problem(self):
        if not self.area > 0.0:
            return "area light of zero size"
        return _zero("normal", self.normal)

    def moved(self, origin):
        return replace(self, center=np.asarray(self.center, np.float64) - origin)


LIGHT_TYPES = (PointLight, SpotLight, SunLight, AreaLight)


@dataclass(frozen=True)
class Environment:
    """The world's image: the radiance arriving from direction d is strength x the equirectangular image
    (Scene.textures[image]) at frame @ d, with Cycles' layout: the image's centre column looks along the
    frame's +X, its left edge along -X through +Y... (u = (pi - atan2(y, x)) / 2 pi), its top row up +Z."""

    image: int                  # into Scene.textures
    strength: np.ndarray        # (3,) the Background node's colour factor times its Strength
    frame: np.ndarray = field(default_factory=lambda: np.eye(3))   # (3, 3) world -> image directions, orthogonal


# --- camera ----------------------------------------------------------------------

@dataclass(frozen=True)
class Camera:
    """A pinhole or orthographic camera; clip space as Blender's projection matrices (OpenGL)."""

    to_world: np.ndarray    # (4, 4) camera -> world; the camera looks along its -Z
    projection: np.ndarray  # (4, 4) camera -> clip space, with lens, sensor fit and shift
    width: int
    height: int
    orthographic: bool = False
    # Depth of field, as Blender's camera gives it to Cycles: a thin lens of radius `aperture` in scene units
    # (0: a pinhole) focused on the plane `focus_distance` along the view axis; the opening is round
    # (blades 0) or a regular polygon of `blades` corners turned by `blade_rotation` radians, and
    # `aperture_ratio` times as high as it is wide (an anamorphic lens's oval bokeh).
    aperture: float = 0.0
    focus_distance: float = 0.0
    blades: int = 0
    blade_rotation: float = 0.0
    aperture_ratio: float = 1.0

    def moved(self, origin):
        """The camera moved by -origin (3,) float64."""
        m = np.array(self.to_world, dtype=np.float64)
        m[:3, 3] -= origin
        return replace(self, to_world=m)


# --- settings --------------------------------------------------------------------

@dataclass(frozen=True)
class Settings:
    """Render settings; the names are those of Blender's `scene.photon_map`."""

    global_photons: int = 200_000
    caustic_photons: int = 100_000
    global_gather: int = 100
    caustic_gather: int = 60
    max_radius: float = 0.0
    final_gather_rays: int = 4
    samples: int = 16
    max_depth: int = 16
    seed: int = 0
    filter_width: float = 1.5   # pixel filter width [px] (Blender's Film > Filter Size)
    # Progressive rendering (core/progressive.py): photon passes, each a fresh set of photons read with a
    # smaller gathering radius and another `samples` per pixel; 0 = as many as time_limit allows. A render
    # ends at whichever of passes and time_limit [s] (0 = none) comes first.
    passes: int = 1
    time_limit: float = 0.0
    # Photons where they are seen (core/importance.py, core/aiming.py): the camera's paths mark what the maps
    # are read at, the lights aim their photons there, and photons landing elsewhere are mostly not stored.
    # Off: photons cover the whole scene, as the viewport wants (its view changes all the time).
    importance: bool = True
    # Which pass these settings are for (0-based; the progressive loop sets it): it picks the pass's own
    # random numbers and the point of each pixel's sample sequence its samples start at.
    pass_index: int = 0

    def validate(self):
        """Raise SettingsError naming the first nonsense value; return self when all make sense."""
        def need(ok, message):
            if not ok:
                raise SettingsError(message)
        for f in fields(self):
            value = getattr(self, f.name)
            need(_finite_number(value), f"setting {f.name} = {value!r} is not a finite number")
        need(self.global_photons >= 0, f"global_photons must be 0 or more (got {self.global_photons})")
        need(self.caustic_photons >= 0, f"caustic_photons must be 0 or more (got {self.caustic_photons})")
        need(self.global_gather >= 1, f"global_gather must be at least 1 photon (got {self.global_gather})")
        need(self.caustic_gather >= 1, f"caustic_gather must be at least 1 photon (got {self.caustic_gather})")
        need(self.max_radius >= 0.0, f"max_radius must be 0 (automatic) or a positive distance (got {self.max_radius})")
        need(self.final_gather_rays >= 0, f"final_gather_rays must be 0 or more (got {self.final_gather_rays})")
        need(self.samples >= 1, f"samples must be at least 1 per pixel (got {self.samples})")
        need(self.max_depth >= 1, f"max_depth must be at least 1 (got {self.max_depth})")
        need(0.0 <= self.filter_width <= 16.0, f"filter_width must be between 0 and 16 pixels (got {self.filter_width})")
        need(self.passes >= 0, f"passes must be 0 (until the time limit) or more (got {self.passes})")
        need(self.time_limit >= 0.0, f"time_limit must be 0 (none) or a positive number of seconds (got {self.time_limit})")
        need(self.pass_index >= 0, f"pass_index must be 0 or more (got {self.pass_index})")
        for name in ("global_photons", "caustic_photons", "global_gather", "caustic_gather", "final_gather_rays",
                     "samples", "max_depth", "seed", "passes", "pass_index"):
            value = getattr(self, name)
            whole = isinstance(value, (int, np.integer)) or float(value).is_integer()
            need(whole, f"{name} must be a whole number (got {value!r})")
            need(-2 ** 63 <= value < 2 ** 63, f"{name} = {value} does not fit the engine's 64-bit counters")
        for name in ("global_gather", "caustic_gather"):
            need(getattr(self, name) <= MAX_GATHER, f"{name} = {getattr(self, name)} photons per estimate is more "
                 f"than {MAX_GATHER:,}: estimates that wide blur the whole map and need memory in proportion")
        return self

    def check_against(self, scene):
        """Raise SettingsError for settings that make no sense for this (validated) scene."""
        if len(scene.triangles) == 0:
            return self     # nothing to gather on
        lo, hi = scene.bounds()
        across = float(np.linalg.norm(hi - lo))
        if self.max_radius > across:
            raise SettingsError(f"max_radius = {self.max_radius:g} is larger than the whole scene ({across:.4g} across): "
                                "an estimate that wide averages all the light of the scene; use 0 (chosen from the "
                                "scene's size) or a smaller radius")
        return self


def _finite_number(value):
    """Whether a setting's value is a finite real number (a Python int of any size is one: numpy's isfinite
    refuses those beyond 64 bits)."""
    if isinstance(value, (int, np.integer)):
        return True
    return isinstance(value, (float, np.floating)) and bool(np.isfinite(value))


# The most photons an estimate may gather (global_gather, caustic_gather).
MAX_GATHER = 10_000


# --- the scene -------------------------------------------------------------------

@dataclass(frozen=True)
class Instances:
    """Meshes held once and drawn at many places (rays/instances.py). The triangle table's rows from
    `world_triangles` on are the prototypes' (each a range of rows, in its mesh's own space), and so are the
    vertices from `world_vertices` on; the rows before are the world's own triangles."""

    prototypes: np.ndarray   # (np, 2) int64: first row and count of each prototype's triangles
    prototype: np.ndarray    # (ni,) int32: each instance's prototype
    matrix: np.ndarray       # (ni, 3, 4) float64: world (shifted by -origin) <- the mesh's space
    object: np.ndarray       # (ni,) int32: each instance's object (into Scene.object_names)
    world_triangles: int
    world_vertices: int

    def __len__(self):
        return len(self.prototype)


@dataclass(frozen=True)
class Scene:
    """All triangles of all objects in one table, in world space shifted by -origin; with `instances`, the
    table's last rows are instanced meshes in their own space (Instances)."""

    positions: np.ndarray        # (nv, 3) float32
    triangles: np.ndarray        # (nt, 3) int32 indices into positions
    corner_normals: np.ndarray   # (nt, 3, 3) float32 shading normal at each corner
    material_index: np.ndarray   # (nt,) int32 into materials
    object_index: np.ndarray     # (nt,) int32 into object_names
    object_names: tuple
    materials: Materials
    lights: tuple = ()
    camera: Camera = None
    world: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) background radiance
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world position of local (0, 0, 0)
    film_transparent: bool = False
    textures: Textures = field(default_factory=Textures)
    uv: np.ndarray = None        # (nt, 3, 2) float32 texture coordinates at each corner; None: all zero
    environment: Environment = None   # the world's image; None: the constant `world` radiance
    # The cameras of all the frames rendered with these photon maps (an animation's, in frame order, this
    # frame's among them): photons are placed where any of them, and `camera`, sees (Settings.importance).
    views: tuple = ()
    # What shader programs read (scene.objects): the scene's row and each object's, (1 + objects, width)
    # float32 (a triangle's row is its object_index + 1; None: rows of identity objects), and the meshes'
    # corner attributes by name, (len(attribute_names), nt, 3, 4) float32 (0 where a mesh has none).
    objects: np.ndarray = None
    attributes: np.ndarray = None
    attribute_names: tuple = ()
    instances: Instances = None
    # Participating media (scene.media.Media); None: the scene has none, and pays nothing for them.
    media: Media = None

    @property
    def prim_object(self):
        """(nt,) int32: each triangle's row of `objects` (an instanced mesh's: its first instance's)."""
        return (np.asarray(self.object_index, np.int32) + 1).astype(np.int32)

    @property
    def instance_rows(self):
        """(1 + instances,) int64: the table's triangle count, then each instance's row of `objects`
        (what a hit's triangle number is decoded with: rays/instances.py)."""
        rows = [] if self.instances is None else np.asarray(self.instances.object, np.int64) + 1
        return np.concatenate([[len(self.triangles)], rows]).astype(np.int64)

    def flattened(self):
        """The scene with every instance's triangles copied into the world (what a scene without Embree's
        instances renders; it holds each mesh once per instance)."""
        inst = self.instances
        if inst is None:
            return self
        world, w = self.world_triangles, int(inst.world_vertices)
        positions, triangles = [self.positions[:w]], [self.triangles[:world]]
        normals, material, objects = [self.corner_normals[:world]], [self.material_index[:world]], [self.object_index[:world]]
        uv = [self.uv[:world]]
        attributes = [self.attributes[:, :world]] if self.attributes is not None and len(self.attributes) else None
        base = w
        ranges = np.asarray(inst.prototypes, np.int64)
        for p, matrix, obj in zip(np.asarray(inst.prototype), np.asarray(inst.matrix, np.float64), inst.object):
            first, count = ranges[p]
            tri = self.triangles[first:first + count].astype(np.int64)
            used, local = np.unique(tri, return_inverse=True)
            positions.append((self.positions[used].astype(np.float64) @ matrix[:, :3].T + matrix[:, 3]).astype(np.float32))
            triangles.append((local.reshape(-1, 3) + base).astype(np.int32))
            base += len(used)
            with np.errstate(all="ignore"):
                turned = self.corner_normals[first:first + count].reshape(-1, 3).astype(np.float64) @ np.linalg.inv(matrix[:, :3])
                turned /= np.linalg.norm(turned, axis=1, keepdims=True)
            normals.append(np.nan_to_num(turned).reshape(-1, 3, 3).astype(np.float32))
            material.append(self.material_index[first:first + count])
            objects.append(np.full(count, obj, np.int32))
            uv.append(self.uv[first:first + count])
            if attributes is not None:
                attributes.append(self.attributes[:, first:first + count])
        return replace(self, positions=np.concatenate(positions), triangles=np.concatenate(triangles),
                       corner_normals=np.concatenate(normals), material_index=np.concatenate(material),
                       object_index=np.concatenate(objects), uv=np.concatenate(uv),
                       attributes=np.concatenate(attributes, axis=1) if attributes is not None else self.attributes,
                       instances=None)

    @property
    def world_triangles(self):
        """How many of the table's triangles are the world's own (the rest are instanced meshes')."""
        return len(self.triangles) if self.instances is None else int(self.instances.world_triangles)

    def __post_init__(self):
        if self.objects is None:
            object.__setattr__(self, "objects", object_table([ObjectInfo()] * len(self.object_names), self.origin))
        if self.uv is None:
            object.__setattr__(self, "uv", np.zeros((len(self.triangles), 3, 2), np.float32))

    @property
    def triangle_count(self):
        return int(len(self.triangles))


    def bounds(self):
        """(lo, hi) of the positions that triangles use (instances' where they are drawn), float64; zeros
        for an empty scene."""
        points = [self.positions[np.unique(self.triangles[:self.world_triangles])].astype(np.float64)]
        if self.instances is not None and len(self.instances):
            inst = self.instances
            boxes = []
            for first, count in np.asarray(inst.prototypes, np.int64):
                used = self.positions[np.unique(self.triangles[first:first + count])].astype(np.float64)
                lo, hi = (used.min(axis=0), used.max(axis=0)) if len(used) else (np.zeros(3), np.zeros(3))
                boxes.append(np.array([[(hi if i >> a & 1 else lo)[a] for a in range(3)] for i in range(8)]))
            corners = np.stack(boxes)[np.asarray(inst.prototype)]                  # (ni, 8, 3)
            matrix = np.asarray(inst.matrix, np.float64)
            points.append((np.einsum("kij,kcj->kci", matrix[:, :, :3], corners) + matrix[:, None, :, 3]).reshape(-1, 3))
        if self.media is not None and len(self.media.boundary_triangles):
            # (a fog box larger than the surfaces is part of the scene: distant lights' photons start outside it)
            points.append(self.media.boundary_positions[np.unique(self.media.boundary_triangles)].astype(np.float64))
        points = np.concatenate(points)
        if len(points) == 0:
            return np.zeros(3), np.zeros(3)
        return points.min(axis=0), points.max(axis=0)

    @cached_property
    def emissive_triangles_any(self):
        return bool(np.any(self.materials.emission > 0.0))

    def emissive_triangles(self):
        """Indices of the world's triangles whose material emits (an instanced mesh emits none: the builder
        draws a mesh whose material emits as world triangles)."""
        emits = np.any(self.materials.emission > 0.0, axis=1)
        return np.flatnonzero(emits[self.material_index[:self.world_triangles]])

    def has_light(self):
        return (bool(self.lights) or len(self.emissive_triangles()) > 0 or bool(np.any(self.world > 0.0))
                or self.environment is not None)


def empty_scene(**kwargs):
    """A scene with no triangles (tests and builders start from it)."""
    base = dict(positions=np.zeros((0, 3), np.float32), triangles=np.zeros((0, 3), np.int32),
                corner_normals=np.zeros((0, 3, 3), np.float32), material_index=np.zeros(0, np.int32),
                object_index=np.zeros(0, np.int32), object_names=(), materials=Materials.build([default_material()]))
    base.update(kwargs)
    return Scene(**base)


# --- validation ------------------------------------------------------------------

# A triangle is degenerate when its area is below this share of the square of
# its longest edge: such slivers have no usable normal in float32.
DEGENERATE_AREA_RATIO = 1e-10


def validate(scene):
    """Return (scene, warnings): the scene with bad input repaired or removed, and what was done.

    Raises SceneError when nothing can be rendered (no camera).
    """
    warnings = []
    if scene.camera is None:
        raise SceneError("the scene has no camera: add a camera and make it the scene's active camera")
    if scene.camera is not None:
        cam = scene.camera
        if cam.width < 1 or cam.height < 1:
            raise SceneError(f"the render resolution {cam.width} x {cam.height} has no pixels")
        if not (np.all(np.isfinite(cam.to_world)) and np.all(np.isfinite(cam.projection))):
            raise SceneError("the camera's transform or lens is not finite")
        for what, m in (("transform", np.asarray(cam.to_world, np.float64)[:3, :3]),
                        ("lens (projection)", np.asarray(cam.projection, np.float64))):
            if not np.linalg.svd(m, compute_uv=False).min() > 1e-12 * max(np.abs(m).max(), 1e-300):
                raise SceneError(f"the camera's {what} is flat: it maps the scene to no image "
                                 "(a camera scaled to nothing, or a lens of zero size)")
        scene = replace(scene, camera=_validate_lens(cam, warnings))
    scene = replace(scene, views=_validate_views(scene.views, warnings))

    scene = _validate_geometry(scene, warnings)
    scene = _rebase(scene)
    # images of radiance (the world's, emission textures') are not clamped to [0, 1], unless a material
    # also reads one as a reflectance
    mats = scene.materials
    reflecting = set(np.concatenate([np.asarray(a).ravel() for a in (mats.texture, mats.normal_texture,
                                                                    mats.roughness_texture, mats.mix_texture,
                                                                    mats.alpha_texture)]).tolist())
    radiant = set(int(i) for i in np.asarray(mats.emission_texture) if i >= 0) - reflecting
    if scene.environment is not None:
        radiant.add(int(scene.environment.image))
    scene = replace(scene, textures=_validate_textures(scene.textures, warnings, radiant, _image_readers(scene)))
    scene = replace(scene, materials=_validate_materials(scene.materials, warnings, len(scene.textures)))
    scene = replace(scene, media=validate_media(scene.media, scene.materials, scene.object_names, warnings))
    scene = replace(scene, lights=tuple(_validate_lights(scene.lights, warnings)))
    world = np.asarray(scene.world, dtype=np.float64)
    if not np.all(np.isfinite(world)) or np.any(world < 0.0):
        warnings.append(f"World: background colour {world.tolist()} is not a finite non-negative colour; using black")
        world = np.zeros(3)
    scene = replace(scene, world=world, environment=_validate_environment(scene, warnings))
    if not scene.has_light():
        warnings.append("the scene has no lights (no light objects, no emissive materials, black world): "
                        "the light passes are black")
    return scene, warnings


def _validate_geometry(scene, warnings):
    pos = np.asarray(scene.positions, dtype=np.float32)
    tri = np.asarray(scene.triangles, dtype=np.int64)
    nt = len(tri)
    if nt == 0:
        return scene
    bad_index = np.any((tri < 0) | (tri >= len(pos)), axis=1)
    safe = np.where(bad_index[:, None], 0, tri)
    corners = pos[safe].astype(np.float64)                          # (nt, 3, 3)
    non_finite = ~np.all(np.isfinite(corners), axis=(1, 2)) | bad_index
    with np.errstate(invalid="ignore", over="ignore"):
        e1 = corners[:, 1] - corners[:, 0]
        e2 = corners[:, 2] - corners[:, 0]
        e3 = corners[:, 2] - corners[:, 1]
        cross = np.cross(e1, e2)
        area2 = np.sqrt(np.einsum("ij,ij->i", cross, cross))
        longest2 = np.max(np.stack([np.einsum("ij,ij->i", e, e) for e in (e1, e2, e3)]), axis=0)
        degenerate = ~non_finite & ~(area2 > DEGENERATE_AREA_RATIO * longest2)
    drop = non_finite | degenerate
    mat = np.asarray(scene.material_index, dtype=np.int64)
    # an instanced mesh's triangles are in its own space: they coincide with no other mesh's
    group = _groups(scene)
    duplicate = _duplicates(corners, mat * (int(group.max(initial=0)) + 1) + group, ~drop)
    drop |= duplicate

    names = scene.object_names
    obj = np.asarray(scene.object_index)
    for o in np.unique(obj[duplicate]):
        n_dup = int(np.count_nonzero(duplicate & (obj == o)))
        warnings.append(f"Object '{_name(names, o)}': skipped {n_dup} triangles that coincide with another "
                        "of the same material (a duplicated face would emit or block twice)")
    for o in np.unique(obj[non_finite | degenerate]):
        parts = []
        n_bad = int(np.count_nonzero(non_finite & (obj == o)))
        n_deg = int(np.count_nonzero(degenerate & (obj == o)))
        if n_bad:
            parts.append(f"{n_bad} with NaN, infinite or missing vertices")
        if n_deg:
            parts.append(f"{n_deg} of zero area")
        warnings.append(f"Object '{_name(names, o)}': skipped {' and '.join(parts)} triangles")

    keep = ~drop
    normals = np.asarray(scene.corner_normals, dtype=np.float32)[keep]
    # Shading normals that are not finite unit vectors are replaced by the
    # geometric normal; a normal on the far side of the face is kept (custom
    # normals may do that on purpose) and handled by the shading code.
    ng = cross[keep] / area2[keep][:, None]
    length = np.linalg.norm(normals.astype(np.float64), axis=2)
    bad_normal = ~np.isfinite(length) | (length < 1e-6)
    if np.any(bad_normal):
        for o in np.unique(obj[keep][np.any(bad_normal, axis=1)]):
            warnings.append(f"Object '{_name(names, o)}': replaced invalid shading normals by face normals")
        fixed = np.where(bad_normal[:, :, None], ng[:, None, :], normals / np.where(bad_normal, 1.0, length)[:, :, None])
        normals = fixed.astype(np.float32)
    else:
        normals = (normals / length[:, :, None]).astype(np.float32)

    # Vertices that no kept triangle uses may be NaN; zero them so that nothing
    # downstream (bounds, Embree) ever reads a non-finite coordinate.
    pos = pos.copy()
    pos[~np.all(np.isfinite(pos), axis=1)] = 0.0
    mat = mat[keep]
    n_mat = len(scene.materials)
    no_material = (mat < 0) | (mat >= n_mat)
    for o in np.unique(obj[keep][no_material]):
        warnings.append(f"Object '{_name(names, o)}': {int(np.count_nonzero(no_material & (obj[keep] == o)))} "
                        f"triangles name no material (the table has {n_mat}); they take material "
                        f"'{scene.materials.names[0]}'")
    mat = np.where(no_material, 0, mat)
    uv = np.asarray(scene.uv, np.float32)[keep]
    if not np.all(np.isfinite(uv)):
        for o in np.unique(obj[keep][~np.all(np.isfinite(uv), axis=(1, 2))]):
            warnings.append(f"Object '{_name(names, o)}': texture coordinates that are not finite are set to 0")
        uv = np.where(np.isfinite(uv), uv, np.float32(0.0))
    attributes = scene.attributes
    if attributes is not None and len(attributes):
        attributes = np.ascontiguousarray(np.nan_to_num(np.asarray(attributes, np.float32)[:, keep]), np.float32)
    return replace(scene, positions=pos, triangles=tri[keep].astype(np.int32), corner_normals=normals,
                   material_index=mat.astype(np.int32), object_index=obj[keep].astype(np.int32),
                   uv=np.ascontiguousarray(uv, np.float32), attributes=attributes,
                   instances=_validate_instances(scene, keep, warnings))


def _groups(scene):
    """(nt,) int64: 0 for the world's triangles, 1 + p for prototype p's."""
    group = np.zeros(len(scene.triangles), np.int64)
    if scene.instances is not None:
        for p, (first, count) in enumerate(np.asarray(scene.instances.prototypes, np.int64)):
            group[first:first + count] = 1 + p
    return group


def _validate_instances(scene, keep, warnings):
    """The instances of a scene whose triangles `keep` (nt,) are kept: the prototypes' ranges in the kept
    table, without the instances whose matrix is not finite or flattens their mesh, or whose mesh kept no
    triangle (each named)."""
    inst = scene.instances
    if inst is None:
        return None
    before = np.concatenate([[0], np.cumsum(keep)])
    ranges = np.asarray(inst.prototypes, np.int64).reshape(-1, 2)
    firsts = before[ranges[:, 0]]
    counts = before[ranges[:, 0] + ranges[:, 1]] - firsts
    matrix = np.asarray(inst.matrix, np.float64).reshape(-1, 3, 4)
    prototype = np.asarray(inst.prototype, np.int64)
    ok = np.all(np.isfinite(matrix), axis=(1, 2))
    with np.errstate(all="ignore"):
        det = np.where(ok, np.linalg.det(np.where(ok[:, None, None], matrix, 0.0)[:, :, :3]), 0.0)
        scale = np.abs(np.where(ok[:, None, None], matrix, 0.0)[:, :, :3]).max(axis=(1, 2), initial=0.0)
    flat = ok & ~(np.abs(det) > 1e-12 * scale ** 3)
    names, objects = scene.object_names, np.asarray(inst.object)
    for bad, why in ((~ok, "its transform is not finite"), (flat, "its transform is flat (scaled to nothing)")):
        for o in np.unique(objects[bad]):
            n = int(np.count_nonzero(bad & (objects == o)))
            warnings.append(f"Object '{_name(names, o)}': {n} instance{'s' if n != 1 else ''} left out: {why}")
    good = ok & ~flat & (counts[prototype] > 0 if len(prototype) else np.zeros(0, bool))
    return Instances(prototypes=np.stack([firsts, counts], axis=1).astype(np.int64),
                     prototype=prototype[good].astype(np.int32), matrix=matrix[good],
                     object=objects[good].astype(np.int32), world_triangles=int(before[inst.world_triangles]),
                     world_vertices=int(inst.world_vertices))


def _duplicates(corners, material, candidate):
    """(nt,) True for each candidate triangle whose corners (in any order) and material equal those of an
    earlier candidate. corners (nt, 3, 3) float64.

    Triangles are hashed by an order-independent sum of per-corner hashes of
    the float32 coordinates' bits, so that this costs one sort; equal hashes
    are then compared exactly.
    """
    nt = len(corners)
    out = np.zeros(nt, bool)
    at = np.flatnonzero(candidate)
    if len(at) < 2:
        return out
    c = (corners[at].astype(np.float32) + np.float32(0.0))      # + 0 turns -0.0 into 0.0
    bits = c.view(np.uint32).astype(np.uint64)                   # (k, 3 corners, 3 coordinates)
    with np.errstate(over="ignore"):
        h = (bits[..., 0] * np.uint64(0x9E3779B97F4A7C15)) ^ (bits[..., 1] * np.uint64(0xC2B2AE3D27D4EB4F)) \
            ^ (bits[..., 2] * np.uint64(0x165667B19E3779F9))
        h ^= h >> np.uint64(31)
        h *= np.uint64(0xBF58476D1CE4E5B9)
        h ^= h >> np.uint64(29)
        key = h.sum(axis=1, dtype=np.uint64) + material[at].astype(np.uint64) * np.uint64(0x94D049BB133111EB)
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    if len(same) == 0:
        return out
    # exact check: the corners sorted by their hash, and the material
    by_corner = np.take_along_axis(c, np.argsort(h, axis=1)[:, :, None], axis=1).reshape(-1, 9)
    a, b = order[same], order[same + 1]
    equal = np.all(by_corner[a] == by_corner[b], axis=1) & (material[at][a] == material[at][b])
    out[at[b[equal]]] = True
    return out


def _rebase(scene):
    """The scene shifted so that its geometry's bounds are centred on the origin, when that gains precision.

    float32 positions far from the origin have a coarse grid, and ray offsets
    scale with the coordinates' magnitude (geometry.OFFSET_SCALE): a scene
    built 1e5 units away without SceneBuilder's rebasing would get offsets
    of about a unit. The shift is exact for the float32 vertices (their grid
    is finer near the origin); lights and camera move in float64.
    """
    if len(scene.triangles) == 0:
        return scene
    lo, hi = scene.bounds()
    center = 0.5 * (lo + hi)
    if np.max(np.abs(center)) <= np.max(hi - lo):
        return scene    # the origin is within the scene's own size: nothing to gain
    positions = scene.positions
    instances = scene.instances
    if instances is None:
        positions = (positions.astype(np.float64) - center).astype(np.float32)
    else:
        # an instanced mesh stays in its own space; its instances move
        w = instances.world_vertices
        positions = np.concatenate([(positions[:w].astype(np.float64) - center).astype(np.float32), positions[w:]])
        matrix = np.array(instances.matrix, np.float64)
        matrix[:, :, 3] -= center
        instances = replace(instances, matrix=matrix)
    return replace(scene, positions=positions, instances=instances,
                   lights=tuple(shifted(light, center) for light in scene.lights),
                   camera=shifted(scene.camera, center), views=tuple(shifted(v, center) for v in scene.views),
                   origin=np.asarray(scene.origin, np.float64) + center, objects=moved_table(scene.objects, center),
                   media=None if scene.media is None else scene.media.moved(center))


def _validate_environment(scene, warnings):
    """The world's image as it can be rendered: None (the constant colour) where it cannot."""
    env = scene.environment
    if env is None:
        return None
    image = int(env.image)
    if not 0 <= image < len(scene.textures):
        warnings.append(f"World: its image {image} is not among the scene's {len(scene.textures)} images; "
                        "using the constant background colour")
        return None
    name = scene.textures.names[image]
    strength = np.asarray(env.strength, np.float64).reshape(-1)
    strength = np.broadcast_to(strength, (3,)) if strength.size in (1, 3) else np.full(3, np.nan)
    if not np.all(np.isfinite(strength)) or np.any(strength < 0.0):
        warnings.append(f"World: the strength {strength.tolist()} of image '{name}' is not a finite non-negative "
                        "colour; the world is black")
        return None
    frame = np.asarray(env.frame, np.float64)
    if frame.shape != (3, 3) or not np.all(np.isfinite(frame)) or abs(np.linalg.det(frame)) < 1e-12:
        warnings.append(f"World: the mapping of image '{name}' is not an invertible rotation; using none")
        frame = np.eye(3)
    # the rotation nearest the mapping (a mirror stays a mirror): directions keep their solid angle
    u, _, vt = np.linalg.svd(frame)
    orthogonal = u @ vt
    if not np.allclose(frame, orthogonal, atol=1e-6 * max(1.0, np.abs(frame).max())):
        scale = np.linalg.svd(frame, compute_uv=False)
        if not np.allclose(scale, scale[0], rtol=1e-6):
            warnings.append(f"World: the mapping of image '{name}' scales directions unevenly; only its rotation "
                            "is used")
    if not np.any(strength > 0.0):
        return None
    return replace(env, image=image, strength=strength.copy(), frame=orthogonal)


def _image_readers(scene):
    """{image: "material 'A', material 'B'"} of every image something in `scene` reads (the world's too), so
    that a warning about an image says where it shows."""
    readers = {}
    mats = scene.materials
    for column in (mats.texture, mats.normal_texture, mats.roughness_texture, mats.mix_texture, mats.alpha_texture,
                   mats.emission_texture):
        for row, image in enumerate(np.asarray(column).tolist()):
            if image >= 0 and f"material '{mats.names[row]}'" not in readers.setdefault(image, []):
                readers[image].append(f"material '{mats.names[row]}'")
    if scene.environment is not None:
        readers.setdefault(int(scene.environment.image), []).append("the world")
    return {image: ", ".join(names) for image, names in readers.items()}


def _validate_textures(textures, warnings, radiant=(), readers=None):
    """Textures with every texel a colour in [0, 1]: they scale reflectances, which must stay within 1.
    The images in `radiant` give radiance (the world's): finite and non-negative, with no upper bound.
    readers: what reads each image (_image_readers), named in the warnings."""
    texels = textures.texels
    if len(textures) == 0 or (np.all(np.isfinite(texels)) and texels.min() >= 0.0 and texels.max() <= 1.0):
        return textures
    texels = texels.copy()
    for image, (offset, w, h, _, _, encoding) in enumerate(textures.info):
        if encoding != 0:
            continue                        # bytes: within [0, 1] by what they are
        part = texels[offset:offset + w * h]
        read_by = (readers or {}).get(image)
        label = f"Image '{textures.names[image]}'" + (f" (read by {read_by})" if read_by else "")
        bad = ~np.isfinite(part)
        if np.any(bad):
            warnings.append(f"{label}: {int(np.count_nonzero(np.any(bad, axis=1)))} texels are not finite numbers; "
                            "they are black")
            part[bad] = 0.0
        if image in radiant:
            if part.min() < 0.0:
                warnings.append(f"{label}: negative radiance (down to {part.min():.3g}) is black")
                np.maximum(part, 0.0, out=part)
            continue
        if part.min() < 0.0 or part.max() > 1.0:
            warnings.append(f"{label}: colours outside [0, 1] (from {part.min():.3g} to "
                            f"{part.max():.3g}) colour a surface's reflectance; clamped to [0, 1]")
            np.clip(part, 0.0, 1.0, out=part)
    return replace(textures, texels=texels)


def _validate_materials(m, warnings, texture_count=0):
    """The material table with every value the renderer cannot use repaired, each repair named in `warnings`."""
    numbers = _material_numbers(m, warnings)
    textures = _material_textures(m, warnings, texture_count)
    blends = _material_blends(m, warnings, textures)
    # (the shared program is the slots' own programs computed at once: without a slot it is not read)
    program = np.array(m.program, np.int32)
    program[(program >= texture_count) | (program < -1)] = -1
    return replace(m, **numbers, **blends, **textures, program=program)


def _material_numbers(m, warnings):
    """The reflectances, emission, IORs, coat and roughness per material, as float32 within their ranges."""
    diffuse, specular, transmission = (np.array(a, dtype=np.float64) for a in (m.diffuse, m.specular, m.transmission))
    emission = np.array(m.emission, dtype=np.float64)
    ior = np.array(m.ior, dtype=np.float64)
    rough = np.array(m.roughness, dtype=np.float64)
    coat = np.array(m.coat, dtype=np.float64)
    coat_ior = np.array(m.coat_ior, dtype=np.float64)
    for i, name in enumerate(m.names):
        notes = []
        dst = np.stack([diffuse[i], specular[i], transmission[i]])
        if not np.all(np.isfinite(dst)) or np.any(dst < 0.0):
            notes.append("reflectance or transmission outside [0, 1] or not a number; clamped")
            dst = np.clip(np.nan_to_num(dst, nan=0.0, posinf=1.0, neginf=0.0), 0.0, None)
        total = dst.sum(axis=0)
        if np.any(total > 1.0 + 1e-6):
            notes.append(f"diffuse + specular + transmission = {np.round(total, 3).tolist()} exceeds 1; "
                         "scaled down to conserve energy")
            dst = dst / np.maximum(total, 1.0)
        diffuse[i], specular[i], transmission[i] = dst
        if not np.all(np.isfinite(emission[i])) or np.any(emission[i] < 0.0):
            notes.append("emission is not a finite non-negative colour; set to black")
            emission[i] = 0.0
        if not (np.isfinite(ior[i]) and ior[i] > 0.0):
            notes.append(f"IOR {ior[i]} is not a positive number; using 1.5")
            ior[i] = 1.5
        if not (np.isfinite(coat[i]) and 0.0 <= coat[i] <= 1.0):
            notes.append(f"coat weight {coat[i]} is outside [0, 1]; clamped")
            coat[i] = np.clip(np.nan_to_num(coat[i]), 0.0, 1.0)
        if not (np.isfinite(coat_ior[i]) and coat_ior[i] >= 1.0):
            notes.append(f"coat IOR {coat_ior[i]} is below 1 or not a number; using 1.5")
            coat_ior[i] = 1.5
        if not (np.isfinite(rough[i]) and 0.0 <= rough[i] <= 1.0):
            notes.append(f"roughness {rough[i]} is outside [0, 1]; clamped")
            rough[i] = np.clip(np.nan_to_num(rough[i], nan=0.5), 0.0, 1.0)
        if notes:
            warnings.append(f"Material '{name}': " + "; ".join(notes))
    f32 = lambda a: a.astype(np.float32)
    return dict(diffuse=f32(diffuse), specular=f32(specular), transmission=f32(transmission),
                emission=f32(emission), ior=f32(ior), roughness=f32(rough), coat=f32(coat), coat_ior=f32(coat_ior))


def _material_textures(m, warnings, texture_count):
    """Each texture slot's image index (-1 where the image is not in the scene) and its finite UV mapping."""
    textures = {}
    for kind, index_name, map_name in (("texture", "texture", "uv_map"),
                                       ("normal map", "normal_texture", "normal_uv_map"),
                                       ("roughness texture", "roughness_texture", "roughness_uv_map"),
                                       ("blend texture", "mix_texture", "mix_uv_map"),
                                       ("alpha texture", "alpha_texture", "alpha_uv_map"),
                                       ("emission texture", "emission_texture", "emission_uv_map")):
        texture = np.array(getattr(m, index_name), np.int32)
        lost = (texture >= texture_count) | (texture < -1)
        for i in np.flatnonzero(lost):
            warnings.append(f"Material '{m.names[i]}': its {kind} {int(texture[i])} is not among the scene's "
                            f"{texture_count} images; rendering it without")
        texture[lost] = -1
        uv_map = np.array(getattr(m, map_name), np.float32)
        bad_map = ~np.all(np.isfinite(uv_map), axis=1)
        for i in np.flatnonzero(bad_map & (texture >= 0)):
            warnings.append(f"Material '{m.names[i]}': its {kind}'s mapping is not finite; using the UVs as "
                            "they are")
        uv_map[bad_map] = IDENTITY_UV_MAP
        textures[index_name], textures[map_name] = texture, uv_map
    return textures


def _material_blends(m, warnings, textures):
    """Normal-map strength, bump distance, the blend's partner row and alpha, repaired; a bump distance that is
    not a number leaves the normal map out (textures is changed there)."""
    strength = np.array(m.normal_strength, np.float32)
    bad_strength = ~np.isfinite(strength) | (strength < 0.0)
    for i in np.flatnonzero(bad_strength & (textures["normal_texture"] >= 0)):
        warnings.append(f"Material '{m.names[i]}': normal map strength {strength[i]} is not a non-negative "
                        "number; using 1")
    strength[bad_strength] = 1.0
    bump = np.array(m.bump_distance, np.float32)
    for i in np.flatnonzero(~np.isfinite(bump)):
        warnings.append(f"Material '{m.names[i]}': bump distance {bump[i]} is not a number; the bump map is "
                        "left out")
        textures["normal_texture"][i] = -1
    bump[~np.isfinite(bump)] = 0.0
    mix_with = np.array(m.mix_with, np.int32)
    own = np.arange(len(mix_with))
    wild = (mix_with >= len(mix_with)) | (mix_with < -1) | (mix_with == own)
    wild |= (mix_with >= 0) & (np.where(mix_with >= 0, mix_with[np.clip(mix_with, 0, None)], -1) >= 0)
    for i in np.flatnonzero(wild):
        warnings.append(f"Material '{m.names[i]}': it blends with row {int(mix_with[i])}, which is not a material "
                        "of its own; rendering it without the blend")
    mix_with[wild | (textures["mix_texture"] < 0)] = -1
    alpha = np.array(m.alpha, np.float64)
    for i in np.flatnonzero(~(np.isfinite(alpha) & (alpha >= 0.0) & (alpha <= 1.0))):
        warnings.append(f"Material '{m.names[i]}': alpha {alpha[i]} is outside [0, 1] or not a number; "
                        + ("using 1" if np.isnan(alpha[i]) else "clamped"))
    alpha = np.clip(np.nan_to_num(alpha, nan=1.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return dict(normal_strength=strength, bump_distance=bump, mix_with=mix_with, alpha=alpha.astype(np.float32))


def _validate_lights(lights, warnings):
    for light in lights:
        values = [np.asarray(getattr(light, f.name), dtype=np.float64) for f in fields(light)
                  if f.name not in ("name", "shape") and getattr(light, f.name) is not None]
        if not all(np.all(np.isfinite(v)) for v in values):
            warnings.append(f"Light '{light.name}': position, direction, size or power is not finite; skipped")
            continue
        emitted = np.asarray(light.emitted)
        if np.any(emitted < 0.0):
            warnings.append(f"Light '{light.name}': negative power; skipped")
            continue
        if not np.any(emitted > 0.0):
            warnings.append(f"Light '{light.name}': zero power; skipped")
            continue
        problem = light.problem()
        if problem:
            warnings.append(f"Light '{light.name}': {problem}; skipped")
            continue
        yield light.repaired()


def _name(names, index):
    return names[index] if 0 <= index < len(names) else f"#{index}"


# --- building ----------------------------------------------------------------------

class SceneBuilder:
    """Collects meshes in world space (float64), then builds one Scene rebased near the origin.

    float32 keeps about 7 digits, so a scene 1e5 units from the origin would
    lose millimetres; shifting everything by the centre of the geometry's
    bounds first keeps the precision where the scene is.
    """

    def __init__(self):
        self._meshes = []
        self._materials = []
        self._material_keys = {}
        self._objects = []
        self._images = []
        self._image_keys = {}
        self._infos = []
        self._attribute_names = {}
        self._prototypes = []    # add_mesh's tuples, in the mesh's own space
        self._instances = []     # (prototype, (4, 4) world <- mesh, object)
        self.camera_to_world = None
        self._media = []         # media_from's rows
        self._medium_keys = {}
        self._material_media = {}   # material index -> the medium inside its surfaces
        self._boundaries = []    # (positions, triangles, medium, object) in world space
        self._bounded = set()    # the media a boundary holds
        self._world_medium = -1

    def attribute(self, name):
        """Index of the corner attribute called `name` that a shader program reads, adding it the first time."""
        return self._attribute_names.setdefault(str(name), len(self._attribute_names))

    @property
    def attribute_names(self):
        """The attributes programs read so far, in index order."""
        return tuple(self._attribute_names)

    def texture(self, key, pixels, interpolation="LINEAR", extension="REPEAT", name=None, encoding="LINEAR"):
        """Index of the image texture known as `key` (pixels (h, w, 3 or 4), rows from the bottom, as
        textures.Textures.build takes them), adding it the first time: an image that several materials use
        is held once."""
        if key not in self._image_keys:
            self._image_keys[key] = len(self._images)
            self._images.append((str(name if name is not None else key), pixels, interpolation, extension,
                                 encoding))
        return self._image_keys[key]

    def material(self, key, **row):
        """Index of the material known as `key`, adding it the first time: a MaterialRow named `key` with
        the fields `row` gives (a name there stands for the key's); a field MaterialRow has not is refused."""
        if key not in self._material_keys:
            unknown = sorted(set(row) - {f.name for f in fields(MaterialRow)})
            if unknown:
                raise TypeError(f"material '{key}': MaterialRow has no field {', '.join(map(repr, unknown))}")
            self._material_keys[key] = len(self._materials)
            self._materials.append(MaterialRow(**{"name": str(key), **row}))
        return self._material_keys[key]

    def medium(self, key, scattering, absorption, emission=(0.0, 0.0, 0.0), anisotropy=0.0, density=None):
        """Index of the medium known as `key` (coefficients per unit of length, (3,) each; see scene.media),
        adding it the first time. density: None (homogeneous), a media.DensityGrid that scales the
        coefficients point by point, or the index of a program texture (texture(..., encoding="PROGRAM"))
        whose first output's red is the density at a point of each object the medium fills."""
        if key not in self._medium_keys:
            self._medium_keys[key] = len(self._media)
            self._media.append((str(key), scattering, absorption, emission, anisotropy, density))
        return self._medium_keys[key]

    def fill(self, material, medium):
        """The surfaces of `material` (an index from material()) hold `medium` (from medium()) inside."""
        self._material_media[int(material)] = int(medium)
        return self

    def fills(self, material):
        """Whether any of the materials (indices from material()) holds a medium inside its surfaces."""
        return any(int(m) in self._material_media for m in np.unique(np.asarray(material)))

    def add_medium_boundary(self, name, positions, triangles, medium, info=None):
        """A closed mesh (world space) with no surface of its own, bounding `medium` (from medium()): rays
        pass its faces, entering the medium by their front sides. Each boundary holds a medium of its own
        (the first the medium itself, the others copies of it): where two objects of one fog material
        overlap their media add up, as in Cycles, and a ray that leaves one is still in the other. info:
        the object as a density program sees it (scene.objects.ObjectInfo: its matrix, texture space)."""
        medium = int(medium)
        if medium in self._bounded:
            self._media.append(self._media[medium])
            medium = len(self._media) - 1
        self._bounded.add(medium)
        self._objects.append(str(name))
        self._infos.append(info if info is not None else ObjectInfo())
        self._boundaries.append((np.asarray(positions, np.float64).reshape(-1, 3),
                                 np.asarray(triangles, np.int64).reshape(-1, 3), int(medium), len(self._objects) - 1))
        return self

    def world_medium(self, medium):
        """The medium everywhere (the World's Volume; from medium())."""
        self._world_medium = int(medium)
        return self

    def add_mesh(self, name, positions, triangles, corner_normals=None, material=None, uv=None, info=None,
                 attributes=None):
        """positions (nv, 3) world space; triangles (nt, 3); corner_normals (nt, 3, 3) or None for flat;
        material an index (from material()) or (nt,) indices, None for the default material; uv (nt, 3, 2)
        texture coordinates at the corners, or None (zero); info the object as programs see it
        (objects.ObjectInfo; None: at the origin, unturned); attributes {index from attribute(): (nt, 3, 4)}
        of the corner attributes it has."""
        self._objects.append(str(name))
        self._infos.append(info if info is not None else ObjectInfo())
        self._meshes.append(self._mesh(positions, triangles, corner_normals, material, uv, attributes,
                                       len(self._objects) - 1))
        return self

    def _mesh(self, positions, triangles, corner_normals, material, uv, attributes, obj):
        """A mesh as build() reads it: (positions, triangles, corner normals, material (nt,), object, uv,
        attributes)."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if material is None:
            material = self.material("__default__", name="Default")
        material = np.broadcast_to(np.asarray(material, dtype=np.int64), (len(triangles),))
        if corner_normals is None:
            corner_normals = _flat_normals(positions, triangles)
        uv = np.zeros((len(triangles), 3, 2)) if uv is None else np.asarray(uv, np.float64).reshape(-1, 3, 2)
        return (positions, triangles, np.asarray(corner_normals, dtype=np.float64).reshape(-1, 3, 3), material, obj,
                uv, dict(attributes or {}))

    def add_prototype(self, positions, triangles, corner_normals=None, material=None, uv=None, attributes=None):
        """A mesh to draw at many places (add_instance), in its own space: add_mesh's arguments without a
        name and an object (each instance is an object of its own). Returns its index."""
        self._prototypes.append(self._mesh(positions, triangles, corner_normals, material, uv, attributes, -1))
        return len(self._prototypes) - 1

    def add_instance(self, prototype, matrix, name, info=None):
        """Draw prototype `prototype` (add_prototype's index) at `matrix` (4, 4; world <- the mesh's space)
        as the object `name` (info: as add_mesh's; its matrix should be `matrix`)."""
        if not 0 <= int(prototype) < len(self._prototypes):
            raise IndexError(f"instance '{name}': there is no prototype {prototype}")
        self._objects.append(str(name))
        self._infos.append(info if info is not None else ObjectInfo(matrix=np.asarray(matrix, np.float64)))
        self._instances.append((int(prototype), np.asarray(matrix, np.float64).reshape(4, 4), len(self._objects) - 1))
        return self

    def _emits(self, material):
        rows = self._materials or [default_material()]
        # (a material index outside the table is validate()'s material 0)
        return any(np.any(np.asarray(rows[m if 0 <= m < len(rows) else 0].emission, np.float64) > 0.0)
                   for m in np.unique(material))

    def _placed(self):
        """The world's meshes and the prototypes to instance, with (prototype, matrix, object) of each
        instance: a prototype drawn once, or whose material emits (lights are built from the world's
        triangles), is drawn as world triangles instead."""
        meshes = list(self._meshes)
        drawn = np.bincount([p for p, _, _ in self._instances], minlength=len(self._prototypes))
        emits = [self._emits(mesh[3]) for mesh in self._prototypes]
        kept, placed = {}, []
        for p, matrix, obj in self._instances:
            pos, tri, cn, mat, _, uv, attributes = self._prototypes[p]
            if drawn[p] < 2 or emits[p] or any(int(m) in self._material_media for m in np.unique(mat)):
                with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                    world = pos @ matrix[:3, :3].T + matrix[:3, 3]
                    linear = matrix[:3, :3]
                    normal = np.linalg.inv(linear).T if np.linalg.det(linear) != 0.0 else linear
                    turned = cn.reshape(-1, 3) @ normal.T
                    turned = (turned / np.linalg.norm(turned, axis=1, keepdims=True)).reshape(-1, 3, 3)
                if np.linalg.det(linear) < 0.0 and self.fills(mat):
                    # mirrored: the winding reversed, so that a medium's surface still faces out
                    tri, turned, uv = tri[:, ::-1], turned[:, ::-1], uv[:, ::-1]
                    attributes = {k: v[:, ::-1] for k, v in attributes.items()}
                meshes.append((world, tri, turned, mat, obj, uv, attributes))
                continue
            if p not in kept:
                kept[p] = len(kept)
            placed.append((kept[p], matrix, obj))
        prototypes = [self._prototypes[p] for p in sorted(kept, key=kept.get)]
        return meshes, prototypes, placed

    def build(self, camera=None, lights=(), world=(0.0, 0.0, 0.0), film_transparent=False, rebase=True,
              environment=None, views=()):
        """The scene; environment an Environment whose image is one of texture()'s indices, or None; views
        the cameras of all the frames rendered with the same maps (Scene.views)."""
        meshes, prototypes, placed = self._placed()
        all_pos = [m[0] for m in meshes] + [b[0] for b in self._boundaries]
        if placed:                           # the instances' boxes' corners where they are drawn
            boxes = []
            for pos, *_ in prototypes:
                finite = pos[np.all(np.isfinite(pos), axis=1)]
                lo, hi = (finite.min(axis=0), finite.max(axis=0)) if len(finite) else (np.zeros(3), np.zeros(3))
                boxes.append(np.array([[(hi if i >> a & 1 else lo)[a] for a in range(3)] for i in range(8)]))
            corners = np.stack(boxes)[[p for p, _, _ in placed]]                      # (ni, 8, 3)
            matrix = np.stack([m for _, m, _ in placed])
            all_pos.append((np.einsum("kij,kcj->kci", matrix[:, :3, :3], corners) + matrix[:, None, :3, 3]).reshape(-1, 3))
        origin = np.zeros(3)
        if rebase and all_pos:
            pos = np.concatenate(all_pos)
            pos = pos[np.all(np.isfinite(pos), axis=1)]
            if len(pos):
                origin = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
        positions, triangles, normals, materials, objects, uvs = [], [], [], [], [], []
        base = 0
        first_instance = {}
        for p, _, obj in placed:
            first_instance.setdefault(p, obj)
        world_triangles = sum(len(m[1]) for m in meshes)
        world_vertices = sum(len(m[0]) for m in meshes)
        ranges, start = [], world_triangles
        for index, (pos, tri, cn, mat, obj, uv, _) in enumerate(meshes + prototypes):
            prototype = index >= len(meshes)
            positions.append(pos if prototype else pos - origin)
            triangles.append(tri + base)
            normals.append(cn)
            materials.append(mat)
            objects.append(np.full(len(tri), first_instance[index - len(meshes)] if prototype else obj))
            uvs.append(uv)
            base += len(pos)
            if prototype:
                ranges.append((start, len(tri)))
                start += len(tri)
        instances = None
        if placed:
            matrix = np.stack([m[:3] for _, m, _ in placed]).astype(np.float64)
            matrix[:, :, 3] -= origin
            instances = Instances(prototypes=np.array(ranges, np.int64).reshape(-1, 2),
                                  prototype=np.array([p for p, _, _ in placed], np.int32), matrix=matrix,
                                  object=np.array([o for _, _, o in placed], np.int32),
                                  world_triangles=int(world_triangles), world_vertices=int(world_vertices))
        cat = lambda parts, shape, dtype: (np.concatenate(parts) if parts else np.zeros(shape)).astype(dtype)
        rows = self._materials or [default_material()]
        return Scene(
            positions=cat(positions, (0, 3), np.float32),
            triangles=cat(triangles, (0, 3), np.int32),
            corner_normals=cat(normals, (0, 3, 3), np.float32),
            material_index=cat(materials, (0,), np.int32),
            object_index=cat(objects, (0,), np.int32),
            object_names=tuple(self._objects),
            materials=Materials.build(rows),
            lights=tuple(shifted(light, origin) for light in lights),
            camera=shifted(camera, origin) if camera is not None else None,
            views=tuple(shifted(v, origin) for v in views),
            world=np.asarray(world, dtype=np.float64),
            origin=origin,
            film_transparent=bool(film_transparent),
            textures=Textures.build(self._images),
            uv=cat(uvs, (0, 3, 2), np.float32),
            environment=environment,
            objects=object_table(self._infos, origin, self.camera_to_world),
            attributes=self._attribute_table(meshes + prototypes),
            attribute_names=self.attribute_names,
            instances=instances,
            media=self._built_media(origin, len(rows)),
        )

    def _built_media(self, origin, materials):
        """The media added (scene.media.Media, boundaries and density grids rebased by origin), or None."""
        if not self._media:
            return None
        medium = np.full(materials, -1, np.int32)
        for m, inside in self._material_media.items():
            if 0 <= m < materials:
                medium[m] = inside
        rows = [row[:5] + (row[5].moved(origin) if isinstance(row[5], DensityGrid) else row[5],) for row in self._media]
        return media_from(rows, self._world_medium, medium,
                          [(pos - origin, tri, m, obj) for pos, tri, m, obj in self._boundaries])

    def _attribute_table(self, placed):
        """(attributes, nt, 3, 4) float32 of the corner attributes of the meshes `placed` (in the order their
        triangles are; 0 where a mesh has none)."""
        count = len(self._attribute_names)
        total = sum(len(m[1]) for m in placed)
        table = np.zeros((count, total, 3, ATTRIBUTE_CORNERS), np.float32)
        start = 0
        for _, tri, _, _, _, _, attributes in placed:
            for index, values in attributes.items():
                values = np.asarray(values, np.float32).reshape(len(tri), 3, -1)[..., :ATTRIBUTE_CORNERS]
                table[index, start:start + len(tri), :, :values.shape[-1]] = values
            start += len(tri)
        return table


def _validate_views(views, warnings):
    """The other frames' cameras that can see anything; those that cannot are left out, with a warning."""
    good = []
    for i, view in enumerate(views or ()):
        ok = (isinstance(view, Camera) and view.width >= 1 and view.height >= 1
              and np.all(np.isfinite(view.to_world)) and np.all(np.isfinite(view.projection)))
        if ok:
            for m in (np.asarray(view.to_world, np.float64)[:3, :3], np.asarray(view.projection, np.float64)):
                ok = ok and np.linalg.svd(m, compute_uv=False).min() > 1e-12 * max(np.abs(m).max(), 1e-300)
        if ok:
            good.append(_validate_lens(view, []))
        else:
            warnings.append(f"the camera of frame view {i} is not finite or is flat; the photons are placed for the "
                            "other frames' cameras")
    return tuple(good)


def _validate_lens(cam, warnings):
    """The camera with a depth of field it can render: without one (a pinhole) when the aperture or the
    focus distance makes no sense, with the polygon and ratio made usable otherwise."""
    values = (cam.aperture, cam.focus_distance, cam.blade_rotation, cam.aperture_ratio)
    if cam.aperture == 0.0:
        return cam
    if not all(math.isfinite(v) for v in values) or cam.aperture < 0.0:
        warnings.append(f"Camera: depth of field with aperture {cam.aperture:g}, focus distance "
                        f"{cam.focus_distance:g}, ratio {cam.aperture_ratio:g} is not finite; rendering without it")
        return replace(cam, aperture=0.0)
    if cam.focus_distance <= 0.0:
        warnings.append(f"Camera: depth of field focused at distance {cam.focus_distance:g}, which is not in "
                        "front of the camera; rendering without depth of field (set a Focus Distance or a "
                        "Focus Object)")
        return replace(cam, aperture=0.0)
    if cam.aperture_ratio <= 0.0:
        warnings.append(f"Camera: aperture ratio {cam.aperture_ratio:g} is not positive; using 1")
        cam = replace(cam, aperture_ratio=1.0)
    # as in Blender, fewer than three blades is a round opening
    return replace(cam, blades=int(cam.blades) if cam.blades >= 3 else 0)


def shifted(record, origin):
    """A light or camera record moved by -origin (directions are unchanged); None stays None."""
    return None if record is None else record.moved(np.asarray(origin, dtype=np.float64))


def _flat_normals(positions, triangles):
    c = positions[triangles] if len(triangles) else np.zeros((0, 3, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
    return np.repeat(n[:, None, :], 3, axis=1)
