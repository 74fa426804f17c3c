"""Photon maps kept between renders: in memory, and optionally in a file.

The maps depend on the scene's geometry, materials, lights and world, on
the photon settings, and on the cameras only through the importance (where
photons are stored and aimed: core/importance.py). `maps_key` hashes exactly
those, so a render whose key matches an earlier one reads that render's maps
instead of tracing photons again (the frames of an animation where only the
camera moves, whose importance covers every frame; any re-render with the
importance off), and any change to what the maps depend on gives a new key.

A file holds one set of maps and the key it was made for; it is read only
when that key equals the wanted one, so a stale file is never used, and a
damaged one (truncated, of another format, with arrays missing or of shapes
that disagree) is refused with the reason, never half read. Files are
written to a temporary name and renamed into place, so a reader on another
machine of a render farm sees a whole file or none.
"""

import hashlib
import json
import os
import tempfile
from collections import OrderedDict
from dataclasses import fields

import numpy as np

from ..kernels import sources
from .irradiance import IrradianceCache
from .photon_map import Occupancy, PhotonMap
from .maps import Maps

# Bumped whenever the file's layout changes (3: photons in their kd-tree's order; 4: the precomputed
# irradiance's estimates at queries no bin serves; 5: the parts a file holds are listed in it).
FORMAT = 5

# Settings the maps depend on (the camera-side settings, caustic_gather among them, are left out).
PHOTON_SETTINGS = ("global_photons", "caustic_photons", "global_gather", "max_radius", "seed", "pass_index")

# maps made by other code (a new release, a fix, a module added or moved) are never read; a change to a module
# that makes no maps costs one tracing, never a stale map
CODE = sources.digest()


def maps_key(scene, settings, scene_digest=None, focus_digest=None):
    """A hex digest of everything the photon maps of `scene` (validated) depend on. scene_digest: the
    scene's scene_key, when made already (a progressive render's passes share it); focus_digest: the
    importance's (Importance.digest), when photons are stored where they are seen: the maps then depend on
    the cameras through it alone, so an animation whose importance covers all its frames keeps one key."""
    h = hashlib.blake2b(digest_size=20)
    h.update((scene_digest or scene_key(scene)).encode())
    h.update(f"|focus {focus_digest}".encode())
    for name in PHOTON_SETTINGS:
        h.update(f"|{getattr(settings, name)!r}".encode())
    # the direct-read indirect estimate exists only when final gathering is off
    h.update(f"|{settings.final_gather_rays == 0}".encode())
    return h.hexdigest()


def scene_key(scene):
    """A hex digest of everything in `scene` (validated) that its photon maps depend on."""
    h = hashlib.blake2b(digest_size=20)

    def add(value):
        if isinstance(value, np.ndarray):
            a = np.ascontiguousarray(value)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            if a.size:
                h.update(memoryview(a).cast("B"))
        else:
            h.update(repr(value).encode())
        h.update(b"|")

    add(FORMAT)
    add(CODE)
    # object_index: caustic photons are aimed at each specular object's bounding sphere
    for name in ("positions", "triangles", "corner_normals", "material_index", "object_index"):
        add(getattr(scene, name))
    # (a scene without instances adds nothing, so that its key stays what it was)
    if scene.instances is not None and len(scene.instances):
        inst = scene.instances
        for value in (inst.prototypes, inst.prototype, inst.matrix, inst.object, inst.world_triangles):
            add(np.asarray(value))
    for f in fields(scene.materials):
        add(getattr(scene.materials, f.name))
    # textures colour the photons that bounce off them
    if scene.materials.textured or scene.environment is not None:
        add(scene.uv)
        add(scene.textures.info)
        add(scene.textures.texels)
        add(scene.textures.bytes)
    # shader programs read the objects' rows and the meshes' attributes (a scene without them adds nothing,
    # so that its key stays what it was)
    if scene.textures.programs():
        add(scene.textures.code)
        add(scene.textures.data)
        add(scene.objects)
        add(scene.attributes)
    for light in scene.lights:
        add(type(light).__name__)
        for f in fields(light):
            value = getattr(light, f.name)
            add(np.asarray(value) if value is not None and not isinstance(value, str) else value)
    add(np.asarray(scene.world, np.float64))
    if scene.environment is not None:
        for f in fields(scene.environment):
            add(np.asarray(getattr(scene.environment, f.name), np.float64))
    return h.hexdigest()


def maps_nbytes(maps):
    """Bytes the maps hold, their kd-trees included."""
    total = 0
    for m in (maps.global_map, maps.caustic_map, maps.irradiance, maps.indirect_irradiance):
        if m is not None:
            total += m.nbytes + m.tree_nbytes
    return total


class MapCache:
    """The maps of the last few renders, by key (a progressive render's passes each have their own);
    with `directory`, also one file per key there.

    At most `entries` sets are kept, and others go once all of them hold
    more than `budget` bytes: first those of earlier renders, the later
    passes of a progressive render before its first ones and otherwise the
    least recently used first, and the maps of the render under way (since
    begin_render) last: when they alone are over the budget, a new set is not
    kept (its first set always is). So an animation whose frames each make
    more passes than fit keeps the first passes for every frame, rather than
    each frame's passes pushing out the ones the next frame reads first.
    """

    def __init__(self, entries=256, budget=1 << 30):
        self.entries, self.budget = entries, budget
        self._maps = OrderedDict()   # key -> (maps, stats, notes)
        self._current = set()        # the keys the render under way has read or kept
        self._pass = {}              # key -> the progressive pass its maps are for

    def begin_render(self):
        """A new render starts: the last one's maps may go before its own."""
        self._current = set()

    def get(self, key, directory=None):
        """(maps, stats, notes, source) for `key`, source "memory" or "file"; None when nothing matches."""
        if key in self._maps:
            self._maps.move_to_end(key)
            self._current.add(key)
            return (*self._maps[key], "memory")
        if directory:
            found = load(file_for(directory, key), key)
            if found is not None:
                self._remember(key, found)
                return (*found, "file")
        return None

    def put(self, key, maps, stats, notes, directory=None, pass_index=0):
        """Keep the maps for `key` (of pass `pass_index` of a progressive render); with `directory`, also write
        them there. Returns the file written or None."""
        self._pass[key] = int(pass_index)
        self._remember(key, (maps, stats, notes))
        if directory:
            path = file_for(directory, key)
            save(path, key, maps, stats, notes)
            return path
        return None

    def ensure_saved(self, key, directory):
        """Write the maps kept for `key` to `directory` unless a file is there (saving was switched on, or the
        folder changed, since they were traced). Returns the file written or None."""
        path = file_for(directory, key)
        if key not in self._maps or os.path.exists(path):
            return None
        save(path, key, *self._maps[key])
        return path

    def clear(self):
        self._maps.clear()
        self._current = set()
        self._pass.clear()

    def _remember(self, key, entry):
        self._maps[key] = entry
        self._maps.move_to_end(key)
        first = not self._current
        self._current.add(key)
        held = sum(maps_nbytes(e[0]) for e in self._maps.values())
        while len(self._maps) > 1 and (len(self._maps) > self.entries or held > self.budget):
            # other renders' maps go first: their later passes first, then the least recently used
            others = [k for k in self._maps if k not in self._current]
            old = max(others, key=lambda k: self._pass.get(k, 0), default=None)
            if old is None:
                if first:
                    break
                old = key        # this render's own maps fill the cache: this set is not kept
                self._current.discard(key)
            held -= maps_nbytes(self._maps.pop(old)[0])
            self._pass.pop(old, None)
            if old == key:
                break

    def __len__(self):
        return len(self._maps)


def file_for(directory, key):
    return os.path.join(directory, f"photon_maps_{key}.npz")


# --- files -------------------------------------------------------------------------

# Each stored object of a set of maps, by the prefix of its arrays in a file, and its type.
_PARTS = (("global_", "global_map", PhotonMap), ("caustic_", "caustic_map", PhotonMap),
          ("irradiance_", "irradiance", IrradianceCache), ("indirect_", "indirect_irradiance", IrradianceCache),
          ("cells_", "caustic_cells", Occupancy))

# The shape of each array of a stored object (a number: that length; "n": as many as the object's
# positions; None: any), checked before a kd-tree is built over them, so that a damaged file is refused
# rather than read out of bounds.
_SHAPES = {
    PhotonMap: {"position": (3, "n"), "power": (3, "n"), "direction": (None, "n"), "normal": (None, "n"),
                "indirect": ("n",), "emitted": (), "probes": (None,)},
    IrradianceCache: {"position": (3, "n"), "normal": (3, "n"), "irradiance": (3, "n"), "radius": ("n",),
                      "cell": (), "origin": (3,), "keys": ("n",), "walled": ("n",)},
    Occupancy: {"cell": (), "origin": (3,), "keys": (None,)},
}


def save(path, key, maps, stats, notes):
    """Write `maps` and the key they were made for to `path`, atomically."""
    parts = [name for _, name, _ in _PARTS if getattr(maps, name) is not None]
    arrays = {"key": np.array(key), "format": np.int64(FORMAT), "max_radius": np.float64(maps.max_radius),
              "parts": np.array(parts, dtype=str), "meta": np.array(json.dumps({"stats": stats, "notes": notes}))}
    for prefix, name, _ in _PARTS:
        if name in parts:
            arrays.update({prefix + field: value for field, value in getattr(maps, name).to_arrays().items()})
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, temporary = tempfile.mkstemp(prefix=".photon_maps_", suffix=".npz", dir=directory)
    try:
        with os.fdopen(fd, "wb") as out:
            np.savez(out, **arrays)
        # mkstemp makes the file private; other machines of a farm, as other users, read it too
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def load(path, key):
    """(maps, stats, notes) from `path` when it holds the maps for `key`; None when absent or made for another.

    A file that cannot be used (truncated, not a photon map file, of another format, with arrays missing
    or of shapes that disagree) raises ValueError naming it and why; the caller traces the maps again.
    """
    if not os.path.exists(path):
        return None
    try:
        # Opened here, so that the file is closed even when numpy fails to read it as an archive.
        with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as data:
            a = {name: data[name] for name in data.files}
    except Exception as error:
        raise ValueError(f"photon map file {path} cannot be read ({type(error).__name__}: {error})") from error
    if "key" not in a or "format" not in a:
        raise ValueError(f"{path} is not a photon map file (it holds no key and format)")
    if str(a["key"]) != key:
        return None
    if a["format"].shape != () or a["format"].dtype.kind not in "iu" or int(a["format"]) != FORMAT:
        raise ValueError(f"photon map file {path} is of format {a['format']}, not {FORMAT} (written by another "
                         "version of Photon Map)")
    try:
        maps = _maps_from(a)
        meta = json.loads(str(a["meta"]))
        stats, notes = meta["stats"], meta["notes"]
        if not isinstance(stats, dict) or not isinstance(notes, list):
            raise ValueError("its figures or notes are not a table and a list")
    except (KeyError, ValueError, TypeError, IndexError) as error:
        raise ValueError(f"photon map file {path} is incomplete ({type(error).__name__}: {error})") from error
    return maps, stats, notes


def _maps_from(arrays):
    """The Maps the named arrays of a file hold (KeyError, ValueError when they are not whole)."""
    maps = Maps(max_radius=float(arrays["max_radius"]))
    kinds = {name: (prefix, kind) for prefix, name, kind in _PARTS}
    for name in arrays["parts"].tolist():
        prefix, kind = kinds[name]
        fields = {field[len(prefix):]: value for field, value in arrays.items() if field.startswith(prefix)}
        _check_shapes(fields, _SHAPES[kind], prefix)
        setattr(maps, name, kind.from_arrays(fields))
    for cache in (maps.irradiance, maps.indirect_irradiance):
        if cache is not None:
            cache.attach(maps.global_map)
    return maps


def _check_shapes(fields, shapes, prefix):
    """Raise ValueError naming the first array of `fields` whose shape is not as `shapes` gives it, or a
    photon map's sample that points past its photons."""
    count = fields["position"].shape[-1] if "position" in fields else None
    for name, shape in shapes.items():
        if name not in fields:
            continue                    # (from_arrays names a missing one that it needs)
        wanted = tuple(count if size == "n" else size for size in shape)
        found = fields[name].shape
        if len(found) != len(wanted) or any(w is not None and f != w for f, w in zip(found, wanted)):
            raise ValueError(f"{prefix}{name} has the shape {found}, not {wanted}")
    probes = fields.get("probes")
    if probes is not None and count is not None and probes.size and not (probes.min() >= 0 and probes.max() < count):
        raise ValueError(f"{prefix}probes point past the map's {count} photons")
