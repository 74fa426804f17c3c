"""A pass's photon maps: read from the map cache when their key matches, else traced (and kept there)."""

from dataclasses import dataclass

from ..maps.map_cache import maps_key
from ..photons.tracing import PhotonStats, trace_maps
from .result import Cancelled


@dataclass(frozen=True)
class RenderContext:
    """What every pass of a render reads to make its maps."""

    scene: object
    geometry: object              # the scene's rays.geometry.Geometry
    lights: list
    warnings: list                # the render's warnings, which a pass adds to
    map_cache: object = None      # maps.map_cache.MapCache, or None: every pass traces its maps
    map_directory: str = None     # where the map cache also saves and reads maps (None: nowhere)
    scene_digest: str = None      # what the maps depend on in the scene, hashed once for all the passes' keys
    aiming: object = None         # seen.Aiming, or None: photons are not aimed where they are seen
    importance_digest: str = None  # the digest of the importance the lights aim by
    media: object = None          # the scene's media (media.crossings.MediaScene), None without


@dataclass(frozen=True)
class PassMaps:
    """A pass's maps (maps.maps.Maps), what tracing them measured, what they are in words, where they came
    from ("traced", "memory" or "file") and their map-cache key (None without a map cache)."""

    maps: object
    stats: PhotonStats
    notes: list
    source: str
    key: str = None


def pass_maps(context, settings, report, bins_from=None):
    """The maps of the pass that `settings` are for (PassMaps); Cancelled when report(fraction, message)
    stops the tracing. bins_from: the previous pass's global map (see tracing.trace_maps); a pass's maps are
    still fixed by its key, since the previous pass's are."""
    cache, directory = context.map_cache, context.map_directory
    key = found = None
    if context.media is not None and cache is not None:
        # a volume map is not kept between renders: a scene with media traces its maps every time
        cache = None
        if directory and settings.pass_index == 0:
            context.warnings.append("the scene has volumes: its photon maps are traced for every render and "
                                    "not saved to or read from the photon map folder")
    if cache is not None:
        key = maps_key(context.scene, settings, context.scene_digest, context.importance_digest)
        try:
            found = cache.get(key, directory)
        except ValueError as error:
            context.warnings.append(f"{error}; tracing the photon maps again")
    if found is not None:
        maps, figures, notes, source = found
        report(1.0, f"Photon maps read from {source}")
        notes = [f"photon maps reused from {source} (nothing they depend on changed): " + "; ".join(notes)]
        if source == "memory" and directory:
            notes += _saved(context, lambda: cache.ensure_saved(key, directory))
        return PassMaps(maps, PhotonStats.from_dict(figures), notes, source, key)
    traced = trace_maps(context.scene, context.geometry, context.lights, settings, report, bins_from,
                        context.aiming.focus() if context.aiming is not None else None, context.media)
    if traced is None:
        raise Cancelled()
    notes = traced.notes
    if cache is not None:
        # the cache keeps the figures by name, as its files hold them
        notes = notes + _saved(context, lambda: cache.put(key, traced.maps, traced.stats.as_dict(), notes,
                                                          directory, settings.pass_index))
    return PassMaps(traced.maps, traced.stats, notes, "traced", key)


def _saved(context, write):
    """Notes on a write of the maps to the map directory; a folder that cannot be written is a warning."""
    try:
        path = write()
    except OSError as error:
        context.warnings.append(f"the photon maps could not be saved in {context.map_directory} ({error}); "
                                "the render goes on")
        return []
    return [f"photon maps saved to {path}"] if path else []
