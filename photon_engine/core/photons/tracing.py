"""Photon tracing (stage 1 of the method): photons from the lights into the global and caustic maps.

Photons are emitted in batches of whole index ranges: photon i of a map
belongs to the light whose share of the count holds i (shares in proportion
to power), and batch b draws from its own random stream, so the maps depend
on the seed alone. A batch is traced bounce by bounce, its live photons
compacted after every bounce.

At each hit: a surface with a diffuse part stores the photon (the global map
at every such hit; the caustic map only when the path since the light was
specular, at least one bounce, and ends there); then Russian roulette over
d / s / t decides what happens next.
"""

import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass

import numpy as np

from ..rays import sampling
from ..kernels import native, timing
from ..lights.base import AtInfinity
from ..lights.build import scene_sphere
from ..lights.emission import Targets, allocate
from ..kernels.threads import run_batches
from ..rays.geometry import FAR, OFFSET_SCALE, Hits
from ..maps.irradiance import IrradianceCache
from ..maps.maps import Maps
from ..maps.photon_map import Occupancy, PhotonMap, encode_octahedral
from ..media import transport
from ..rays.sampling import abs_max, take_columns
from ..surfaces import shading, tables
from ..surfaces.tables import PhotonRays, StoredPhotons

# Photons emitted per batch. Measured on the Cornell box with two threads
# (bench/photon_rate.py): 2^16 and 2^17 trace about 1.8 M bounces/s, 2^14
# about 1.1 M: the later bounces of a small batch are arrays too short for
# numpy, and the threads then contend for the interpreter between calls.
BATCH_PHOTONS = 1 << 16

GLOBAL = "global"
CAUSTIC = "caustic"

# Photon paths end by Russian roulette (at each hit a photon goes on with the probability of the
# surface's albedo, its power unchanged: unbiased), not at a depth: a depth cap takes light from bright
# interiors (at albedo 0.8 a cap of 16 bounces cut 0.8^17 = 2.3% of a closed room's light). Clear glass
# and perfect mirrors have albedo 1, and a photon caught among them would go on at the cost of a ray cast
# per bounce for the whole batch (in the glass and mirror box one photon of a batch ran to 1,024): from
# LONG_PATH bounces on, a photon also goes on only with probability LONG_PATH_SURVIVAL, its power divided
# by it (roulette again, still unbiased; at albedo 0.8, 0.8^64 = 6e-7 of the photons get that far).
# MAX_PHOTON_BOUNCES then only guards against a path that would not end (0.9^960 of them reach it).
LONG_PATH = 64
LONG_PATH_SURVIVAL = 0.9
MAX_PHOTON_BOUNCES = 1024
# In a scene with media a path ends at this many interactions instead (_trace_in_media), its power left
# out: measured on the volume caustic sample (a glass ball in fog), at most 6e-5 of a batch's power is on
# longer paths (0.6% at 64 interactions, where the roulette of long paths would start).
LONG_PATH_IN_MEDIA = 256

# Specular objects beyond this count are aimed at as one bounding sphere:
# the emission pdf sums over every target, per photon.
MAX_TARGETS = 32


@dataclass
class TraceStats:
    """What tracing one map measured. Passes add up with +: counts and seconds summed, bytes the larger
    (one pass's maps are held at a time)."""

    emitted: int = 0      # photons emitted (64-bit: Python int)
    bounces: int = 0      # surface interactions traced (rays cast)
    stored: int = 0
    landed: int = 0       # photons that landed where they could be stored (a surface with a diffuse part)
    seen: int = 0         # of the stored, those stored where the importance says the map is read
    seconds: float = 0.0
    bytes: int = 0        # the map's photons (PhotonMap.nbytes)

    def __add__(self, other):
        return TraceStats(self.emitted + other.emitted, self.bounces + other.bounces, self.stored + other.stored,
                          self.landed + other.landed, self.seen + other.seen, self.seconds + other.seconds,
                          max(self.bytes, other.bytes))

    def as_dict(self, kind):
        """The figures named <kind>_emitted, ... as the map cache's files and the Last Render panel have them."""
        return {f"{kind}_{name}": getattr(self, field) for name, field in _KEYS}

    @classmethod
    def from_dict(cls, kind, figures):
        """The map's figures from as_dict's names, or None when they hold none for `kind`."""
        if f"{kind}_emitted" not in figures:
            return None
        return cls(**{field: figures.get(f"{kind}_{name}", 0) for name, field in _KEYS})


# TraceStats' names in as_dict, in their order there: (name, field)
_KEYS = (("emitted", "emitted"), ("landed", "landed"), ("stored", "stored"), ("stored_seen", "seen"),
         ("bounces", "bounces"), ("seconds", "seconds"), ("bytes", "bytes"))


@dataclass
class PhotonStats:
    """What tracing a pass's maps measured: each map's figures (None: that map was not traced) and the
    precomputed irradiance's build. Passes add up with +, as TraceStats do."""

    global_map: TraceStats = None
    caustic_map: TraceStats = None
    seconds_irradiance: float = None

    def __add__(self, other):
        return PhotonStats(_plus(self.global_map, other.global_map), _plus(self.caustic_map, other.caustic_map),
                           _plus(self.seconds_irradiance, other.seconds_irradiance))

    def as_dict(self):
        """The figures by name (TraceStats.as_dict, and seconds_irradiance): what the map cache's files keep."""
        out = {} if self.global_map is None else self.global_map.as_dict(GLOBAL)
        if self.seconds_irradiance is not None:
            out["seconds_irradiance"] = self.seconds_irradiance
        if self.caustic_map is not None:
            out.update(self.caustic_map.as_dict(CAUSTIC))
        return out

    @classmethod
    def from_dict(cls, figures):
        return cls(TraceStats.from_dict(GLOBAL, figures), TraceStats.from_dict(CAUSTIC, figures),
                   figures.get("seconds_irradiance"))


def _plus(a, b):
    """a + b, where None is nothing."""
    return a if b is None else b if a is None else a + b


@dataclass(frozen=True)
class TracedMaps:
    """What stage 1 hands on: the maps, what tracing them measured, and in words what was traced and what
    was skipped, and why."""

    maps: Maps
    stats: PhotonStats
    notes: list


def can_focus(scene):
    """Whether any surface of the scene reflects or refracts specularly (the caustic map's photons' targets)."""
    return bool(np.any(scene.materials.has_specular[scene.material_index]))


def specular_targets(scene, geometry):
    """Bounding spheres of the objects whose materials can focus light, or None when there are none."""
    if not can_focus(scene):
        return None
    specular = scene.materials.has_specular[scene.material_index]
    world = scene.world_triangles
    objects = scene.object_index[:world][specular[:world]]
    tris = np.flatnonzero(specular[:world])
    corners = np.stack([geometry.v0[:, tris], geometry.v0[:, tris] + geometry.e1[:, tris],
                        geometry.v0[:, tris] + geometry.e2[:, tris]]).astype(np.float64)   # (3 corners, 3, k)
    if scene.instances is not None and len(scene.instances):
        # an instance's focusing triangles: the corners of their box in its mesh's space, where it is drawn
        inst = scene.instances
        boxes = {}
        for p, (first, count) in enumerate(np.asarray(inst.prototypes, np.int64)):
            at = first + np.flatnonzero(specular[first:first + count])
            if len(at):
                pts = np.concatenate([geometry.v0[:, at], geometry.v0[:, at] + geometry.e1[:, at],
                                      geometry.v0[:, at] + geometry.e2[:, at]], axis=1).astype(np.float64)
                lo, hi = pts.min(axis=1), pts.max(axis=1)
                boxes[p] = np.array([[(hi if i >> a & 1 else lo)[a] for a in range(3)] for i in range(9)]).T
        drawn = [k for k, p in enumerate(inst.prototype) if int(p) in boxes]
        if drawn:
            m = np.asarray(inst.matrix, np.float64)[drawn]
            box = np.stack([boxes[int(inst.prototype[k])] for k in drawn])           # (j, 3, 9)
            placed = np.einsum("kij,kjc->kic", m[:, :, :3], box) + m[:, :, 3:]       # (j, 3, 9)
            # as triangles of three corners each: (3 corners, 3, 3 j)
            extra = placed.reshape(len(drawn), 3, 3, 3).transpose(3, 1, 0, 2).reshape(3, 3, -1)
            corners = np.concatenate([corners, extra], axis=2)
            objects = np.concatenate([objects, np.repeat(np.asarray(inst.object)[drawn], 3)])
    keys = np.unique(objects)
    if len(keys) > MAX_TARGETS:
        objects = np.zeros_like(objects)
        keys = np.zeros(1, objects.dtype)
    centers, radii = [], []
    for key in keys:
        pts = corners[:, :, objects == key].transpose(1, 0, 2).reshape(3, -1)
        lo, hi = pts.min(axis=1), pts.max(axis=1)
        center = 0.5 * (lo + hi)
        radius = float(np.sqrt(((pts - center[:, None]) ** 2).sum(axis=0)).max())
        centers.append(center)
        # padded for the rounding of the corners, relative to size and place (no absolute length: the
        # aim must not change with the scene's scale)
        radii.append(radius * (1.0 + 1e-4) + OFFSET_SCALE * float(np.abs(center).max()))
    return Targets(np.stack(centers, axis=1), np.array(radii))


def trace_map(kind, scene, geometry, lights, settings, count, targets=None, report=None, focus=None, media=None):
    """Trace `count` photons into a map of `kind` (GLOBAL or CAUSTIC). Returns (PhotonMap, TraceStats), and
    with media (crossings.MediaScene) a third, the photons scattered in the media (a PhotonMap; the
    global map's only, None for the caustic map's).

    focus (aiming.Focus): store photons only where they are seen, and aim the global map's photons there.
    report(fraction, message) may return False to stop; then None is returned.
    """
    started = time.perf_counter()
    weights = [float(np.mean(light.power())) for light in lights]
    if focus is not None and kind == GLOBAL:
        weights = focus.weights
    if kind == CAUSTIC:
        weights = [w * _target_share(light, targets) for w, light in zip(weights, lights)]
    counts = allocate(count, weights)
    starts = np.concatenate([[0], np.cumsum(counts)])
    total = int(starts[-1])
    batches = -(-total // BATCH_PHOTONS)
    stream = sampling.STREAM_PHOTONS if kind == GLOBAL else sampling.STREAM_CAUSTIC
    stats = TraceStats(emitted=total)
    where = focus.storing(kind == CAUSTIC) if focus is not None else None
    results = {}
    starting = _light_masks(media, lights) if media is not None else None

    def batch(b):
        rng = sampling.rng(settings.seed, stream, b, settings.pass_index)
        lo, hi = b * BATCH_PHOTONS, min(total, (b + 1) * BATCH_PHOTONS)
        parts, mask_parts = [], []
        for index, (light, n, start) in enumerate(zip(lights, counts, starts[:-1])):
            a, z = max(lo, start), min(hi, start + n)
            if z <= a:
                continue
            k = int(z - a)
            aim = focus.aims[index] if focus is not None and kind == GLOBAL else None
            if kind == CAUSTIC:
                photons = light.emit_toward(k, rng, targets)
            elif aim is not None and aim.learned is not None:
                photons = aim.emit(k, rng, aim.learned)
            else:
                photons = light.emit(k, rng)
            photons.power *= np.float32(k / n)  # emit() shares the light's power among k; the light has n
            if starting is not None:
                photons.power *= starting[1][index][:, None]
                mask = starting[0][index]
                # (a light with no one place, an emissive mesh: the media at each photon's start)
                mask_parts.append(np.full(k, mask, np.int64) if mask is not None else media.masks_at(photons.origins))
            parts.append(photons)
        o = np.concatenate([p.origins for p in parts], axis=1)
        d = np.concatenate([p.directions for p in parts], axis=1)
        power = np.concatenate([p.power for p in parts], axis=1)
        if media is not None:
            masks = np.concatenate(mask_parts)
            photons, bounces, tally, scattered = trace(kind, scene, geometry, MAX_PHOTON_BOUNCES, o, d, power, rng,
                                                       where=where, media=media, masks=masks)
            return compact(*photons), bounces, tally, scattered
        photons, bounces, tally = trace(kind, scene, geometry, MAX_PHOTON_BOUNCES, o, d, power, rng, where=where)
        return compact(*photons), bounces, tally

    def done(b, result):
        results[b] = result
        if report is None:
            return True
        return report(len(results) / max(batches, 1), f"Tracing {kind} photons") is not False

    if not run_batches(batch, batches, done):
        return (None, stats) if media is None else (None, stats, None)
    ordered = [results.pop(b) for b in range(batches)]
    volume = None
    if media is not None and kind == GLOBAL:
        parts = [r[3] for r in ordered if r[3][0].shape[1]]
        if parts:
            v = [np.concatenate([p[i] for p in parts], axis=-1) for i in range(4)]
            volume = PhotonMap.from_stored(v[0], v[1], encode_octahedral(v[2]), np.zeros(v[0].shape, np.float16),
                                           v[3].astype(np.uint8), emitted=total)
    stats.bounces = int(sum(r[1] for r in ordered))
    stats.landed = int(sum(r[2][0] for r in ordered))
    stats.seen = int(sum(r[2][1] for r in ordered))
    stored = [r[0] for r in ordered] or [compact(*_NOTHING_STORED)]
    del ordered
    fields = join(stored)
    release_freed_memory()
    stats.seconds = time.perf_counter() - started    # the map's kd-tree, built next, is timed on its own
    photon_map = PhotonMap.from_stored(*fields, emitted=total)
    stats.stored, stats.bytes = len(photon_map), photon_map.nbytes
    if media is not None:
        return photon_map, stats, volume
    return photon_map, stats


def _light_masks(media, lights):
    """Per light: the mask of the media its photons start in (None: found per photon), and the factor (3,) of
    its photons' power
    that reaches the scene (a distant light's photons come from beyond the world's medium, which lets
    none through where it has any extinction, as in Cycles)."""
    masks, factors = [], []
    world = media.media.world
    through = np.ones(3, np.float32)
    if world >= 0:
        through = (np.asarray(media.media.extinction[world]) <= 0.0).astype(np.float32)
    for light in lights:
        center = light.emission_center()
        if isinstance(light, AtInfinity):
            # (its photons start on the scene's bounding sphere, which may lie inside a fog box)
            masks.append(None)
            factors.append(through)
        else:
            masks.append(None if center is None else
                         int(media.masks_at(np.asarray(center, np.float64).reshape(3, 1))[0]))
            factors.append(np.ones(3, np.float32))
    return masks, factors


def compact(position, power, direction, normal, indirect):
    """One batch's stored photons as the map keeps them (35 bytes a photon, not 49 in float32)."""
    return [np.ascontiguousarray(position, np.float32), np.ascontiguousarray(power, np.float32),
            encode_octahedral(direction), np.ascontiguousarray(normal, np.float16),
            np.asarray(indirect, np.uint8)]


def join(stored):
    """The batches' compacted photons (lists of five fields, in batch order) joined into one array per field.

    Joined one field at a time, each batch's piece of a field let go once it
    is copied: the peak is the batches' photons plus one field (35 + 12 bytes
    a photon), not the batches' photons and the whole map.
    """
    n = sum(s[0].shape[-1] for s in stored)
    fields = []
    for i in range(len(stored[0])):
        out = np.empty(stored[0][i].shape[:-1] + (n,), stored[0][i].dtype)
        at = 0
        for s in stored:
            m = s[i].shape[-1]
            out[..., at:at + m] = s[i]
            s[i] = None
            at += m
        fields.append(out)
    return fields


def release_freed_memory():
    """Give the memory freed by the batch threads back to the system (glibc; elsewhere nothing is done).

    glibc keeps what a thread frees in that thread's arena for its next
    allocations; after tracing, the batches' freed photons and temporaries
    (about as large again as the map) would stay resident through the
    kd-tree and irradiance builds, which run on the calling thread.
    """
    global _malloc_trim
    if _malloc_trim is None:
        _malloc_trim = native.malloc_trim() or False
    if _malloc_trim:
        _malloc_trim(0)


_malloc_trim = None


def _target_share(light, targets):
    """Rough share of a light's photons that can reach the targets (for splitting the caustic count)."""
    position = light.emission_center()
    if position is None:
        return 1.0
    to = targets.centers - position.astype(np.float64)
    d2 = (to ** 2).sum(axis=0)
    sin2 = np.minimum(1.0, targets.radii ** 2 / np.maximum(d2, 1e-300))
    return float(np.minimum(1.0, (0.5 * sin2 / (1.0 + np.sqrt(1.0 - sin2))).sum()) + 1e-3)


def trace(kind, scene, geometry, max_depth, o, d, power, rng, where=None, ids=None, media=None, masks=None):
    """Trace one batch of photons from origins o, directions d and powers (3, n).

    Python calls Embree once a bounce; everything at the hits (the surface, the material there, storing,
    roulette, the next ray) is the compiled shading.photon_bounce. where(points, normals, rng) -> (k,)
    float32, when given, is the factor by which each photon that lands is stored: 1 where it is seen (the
    maps are read there), 0 not at all (it bounces on all the same), else its power is multiplied by it.
    ids (n,) int32: each photon's id, returned with the stored ones. Returns ((position, power, direction,
    normal, indirect[, id]) of the stored photons (id only when ids are given), bounces traced, (photons
    that landed where they could be stored, of those the ones stored where seen)).

    media (crossings.MediaScene), with masks (n,) the media each photon starts in: the photons fly through
    the media too (_trace_in_media), and a fourth item is returned, the photons scattered in them.
    """
    if media is not None:
        return _trace_in_media(kind, scene, geometry, max_depth, o, d, power, rng, where, ids, media, masks)
    g = geometry.tables
    mt = tables.scene_material_table(scene)
    index = scene.material_index
    caustic = kind == CAUSTIC
    n = o.shape[1]
    # rows (n, 3) as Embree takes them; each bounce writes the photons going on into the other pair
    rays_o = np.ascontiguousarray(o.T, np.float32)
    rays_d = np.ascontiguousarray(d.T, np.float32)
    power = np.ascontiguousarray(power.T, np.float32)
    next_o, next_d, next_power = np.empty_like(rays_o), np.empty_like(rays_d), np.empty_like(power)
    # Caustic paths end at their first diffuse bounce, so every caustic photon
    # still flying has had only specular bounces.
    bounced, next_bounced = np.zeros(n, bool), np.zeros(n, bool)
    fields = 5 if ids is None else 6
    ids = np.zeros(n, np.int32) if ids is None else np.ascontiguousarray(ids, np.int32)
    next_ids = np.empty_like(ids)
    stored = []
    bounces = landed = seen = 0
    for depth in range(max_depth + 1):          # the hit after emission, then max_depth bounces
        if n == 0:
            break
        if depth == 0:
            hits = _past_the_emitter(geometry, rays_o.T, rays_d.T, geometry.intersect_rows(
                rays_o, rays_d, np.full(n, FAR, np.float32)))
        else:
            if depth >= LONG_PATH:
                n = _roulette_of_long_paths(rng, n, rays_o, rays_d, power, bounced, ids)
                if n == 0:
                    break
            hits = geometry.intersect_rows(rays_o[:n], rays_d[:n], np.full(n, FAR, np.float32))
        bounces += n
        u = sampling.uniform(rng, 4, n)
        kept = [np.empty((3, n), np.float32) for _ in range(4)] + [np.empty(n, bool), np.empty(n, np.int32)]
        with timing.timed("shading"):
            alive, count = shading.photon_bounce(
                g, mt, index, hits, PhotonRays(rays_o[:n], rays_d[:n], power[:n], bounced[:n], ids[:n]), u,
                not caustic or depth > 0, caustic, depth == max_depth,
                PhotonRays(next_o, next_d, next_power, next_bounced, next_ids), StoredPhotons(*kept))
        landed += count
        seen += _keep_seen(kept, count, where, rng, fields, stored)
        rays_o, next_o = next_o, rays_o
        rays_d, next_d = next_d, rays_d
        power, next_power = next_power, power
        bounced, next_bounced = next_bounced, bounced
        ids, next_ids = next_ids, ids
        n = alive

    parts = stored or [_NOTHING_STORED + (np.zeros(0, np.int32),)]
    return (tuple(np.concatenate([s[i] for s in parts], axis=-1) for i in range(fields)), bounces,
            (landed, seen))


def _keep_seen(kept, count, where, rng, fields, stored):
    """Append to stored the first `fields` of a bounce's `count` landed photons (kept, StoredPhotons'
    columns), each stored by the factor where(points, normals, rng) gives it (where None: all, whole).
    Returns how many of them landed where they are seen."""
    if count and where is not None:
        factor = where(kept[0][:, :count], kept[3][:, :count], rng)
        at = np.flatnonzero(factor > 0.0)
        seen = int(np.count_nonzero(factor == 1.0))
        kept, count = [field[..., at] for field in kept], len(at)
        kept[1] *= factor[at]
    else:
        seen = count
    if count:
        stored.append(tuple(field[..., :count] for field in kept[:fields]))
    return seen


def _trace_in_media(kind, scene, geometry, max_depth, o, d, power, rng, where, ids, media, masks):
    """trace() through a scene with media: each photon's segment to the surface it finds is flown through
    the media it crosses (transport.flights); a photon that scatters there is stored in the volume map
    (unless it is a caustic photon, whose path ends there) and goes on from there, one absorbed ends, and
    one that gets through reaches the surface as in trace(). Returns trace()'s three items and the
    scattered photons: (position, power (scattered), direction of travel before, (3, k) float32, and
    indirect (k,) bool: the photon had met something since it left the light)."""
    g = geometry.tables
    mt = tables.scene_material_table(scene)
    index = scene.material_index
    caustic = kind == CAUSTIC
    n = o.shape[1]
    rays_o = np.ascontiguousarray(o.T, np.float32)
    rays_d = np.ascontiguousarray(d.T, np.float32)
    power = np.ascontiguousarray(power.T, np.float32)
    bounced = np.zeros(n, bool)
    masks = np.asarray(masks, np.int64)
    own = np.zeros(n, np.int32) if ids is None else np.ascontiguousarray(ids, np.int32)
    fields = 5 if ids is None else 6
    stored, scattered = [], []
    bounces = landed = seen = 0
    for depth in range(max_depth + 1):
        if n == 0:
            break
        if depth >= LONG_PATH_IN_MEDIA:
            # In media a path ends here: a photon trapped among media and clear glass (scattered, then held
            # by total internal reflection) would otherwise go on with its power raised by the roulette of
            # long paths at each step, and stored 30 times brighter than the rest, a blob in the image.
            break
        hits = geometry.intersect_rows(rays_o, rays_d, np.full(n, FAR, np.float32))
        if depth == 0:
            hits = _past_the_emitter(geometry, rays_o.T, rays_d.T, hits)
        bounces += n
        tmax = np.where(hits.prim >= 0, hits.t, FAR).astype(np.float64)
        crossings = media.crossings(rays_o.T, rays_d.T, tmax)
        status, t_event = np.empty(n, np.int8), np.empty(n, np.float64)
        after, turned = np.empty(n, np.int64), np.empty((n, 3), np.float32)
        with timing.timed("shading"):
            transport.flights(media.tables, crossings, masks, tmax, rays_o, rays_d, power,
                              sampling.uniform(rng, 6, n), status, t_event, after, turned)
        went = np.flatnonzero(status == transport.SCATTERS)
        if len(went):
            at = (rays_o[went].astype(np.float64) + rays_d[went] * t_event[went, None]).astype(np.float32)
            if not caustic:
                scattered.append((at.T, power[went].T, rays_d[went].T, np.full(len(went), depth > 0)))
            else:
                went = went[:0]
        # the surfaces, for the photons that reach them
        reach = np.where(status == transport.REACHES, hits.prim, -1)
        surface_hits = Hits(reach, hits.t, hits.u, hits.v)
        u = sampling.uniform(rng, 4, n)
        next_o, next_d, next_power = np.empty_like(rays_o), np.empty_like(rays_d), np.empty_like(power)
        next_bounced, next_ids = np.empty(n, bool), np.empty(n, np.int32)
        kept = [np.empty((3, n), np.float32) for _ in range(4)] + [np.empty(n, bool), np.empty(n, np.int32)]
        slot = np.arange(n, dtype=np.int32)
        with timing.timed("shading"):
            alive, count = shading.photon_bounce(
                g, mt, index, surface_hits, PhotonRays(rays_o, rays_d, power, bounced, slot), u,
                not caustic or depth > 0, caustic, depth == max_depth,
                PhotonRays(next_o, next_d, next_power, next_bounced, next_ids), StoredPhotons(*kept))
        landed += count
        kept[5] = own[kept[5][:count]] if count else kept[5]
        seen += _keep_seen(kept, count, where, rng, fields, stored)
        # on: the photons the surfaces sent on, then those the media scattered
        came = next_ids[:alive].astype(np.int64)
        surface_masks = media.through_surfaces(after[came], hits.prim[came], rays_d[came].T.astype(np.float64),
                                               next_d[:alive].T.astype(np.float64))
        if depth == max_depth:
            went = went[:0]
        rays_o = np.concatenate([next_o[:alive], (rays_o[went].astype(np.float64)
                                                  + rays_d[went] * t_event[went, None]).astype(np.float32)])
        rays_d = np.concatenate([next_d[:alive], turned[went]])
        power = np.concatenate([next_power[:alive], power[went]])
        bounced = np.concatenate([next_bounced[:alive], np.ones(len(went), bool)])
        own = np.concatenate([own[came], own[went]])
        masks = np.concatenate([surface_masks, after[went]])
        n = len(rays_o)
    parts = stored or [_NOTHING_STORED + (np.zeros(0, np.int32),)]
    photons = tuple(np.concatenate([s[i] for s in parts], axis=-1) for i in range(fields))
    empty = (np.zeros((3, 0), np.float32),) * 3 + (np.zeros(0, bool),)
    volume = tuple(np.concatenate([s[i] for s in scattered], axis=-1) for i in range(4)) if scattered else empty
    return photons, bounces, (landed, seen), volume


def _roulette_of_long_paths(rng, n, o, d, power, bounced, ids):
    """Keep each of the n photons in the first rows of the arrays with probability LONG_PATH_SURVIVAL,
    dividing the power of those kept by it; they are moved to the first rows. Returns how many."""
    keep = np.flatnonzero(rng.random(n) < LONG_PATH_SURVIVAL)
    k = len(keep)
    o[:k], d[:k], bounced[:k], ids[:k] = o[keep], d[keep], bounced[keep], ids[keep]
    power[:k] = power[keep] * np.float32(1.0 / LONG_PATH_SURVIVAL)
    return k


def _past_the_emitter(geometry, o, d, hits):
    """Hits of emitted photons, with a hit within a surface offset of the emission point traced past.

    Such a hit is the surface the light lies on: an area light flush with the
    ceiling, a lamp on a wall, an emissive triangle itself. Stored there, the
    photons would pile up at the light (an estimate without bound); the light
    sampling of the camera pass likewise ignores them (direct._stop_short).
    """
    hit = np.flatnonzero(hits.hit)
    if len(hit) == 0:
        return hits
    eps = np.float32(4.0 * OFFSET_SCALE) * np.maximum(abs_max(take_columns(o, hit)),
                                                          geometry.magnitude_at(hits.prim[hit]))
    close = hits.t[hit] <= eps
    if not np.any(close):
        return hits
    again = hit[close]
    step = 2.0 * eps[close]
    second = geometry.intersect(take_columns(o, again) + take_columns(d, again) * step, take_columns(d, again))
    prim, t, u, v = hits.prim.copy(), hits.t.copy(), hits.u.copy(), hits.v.copy()
    prim[again], t[again], u[again], v[again] = second.prim, second.t + step, second.u, second.v
    return Hits(prim, t, u, v)


# (position, power, direction, normal, indirect) of no photon
_NOTHING_STORED = tuple(np.zeros((3, 0), np.float32) for _ in range(4)) + (np.zeros(0, bool),)


# With max_radius = 0 the search radius is this share of the scene's bounding
# sphere: large enough that k photons are found wherever light arrives at
# all, small enough to stop a sparse region from blurring across the scene.
AUTO_RADIUS_SHARE = 0.1


def search_radius(scene, settings):
    """The largest photon search radius: settings.max_radius, or with 0 a share of the scene's size."""
    if settings.max_radius > 0.0:
        return float(settings.max_radius)
    _, radius = scene_sphere(scene)
    return AUTO_RADIUS_SHARE * radius


def trace_maps(scene, geometry, lights, settings, report=None, bins_from=None, focus=None, media=None):
    """Stage 1: the global and caustic maps, as the scene needs them: TracedMaps, or None when report stopped
    the tracing.

    bins_from: the previous pass's global map, whose photons place the bins of this pass's precomputed
    irradiance (IrradianceCache.build). focus (aiming.Focus): photons stored only where they are seen, the
    global map's aimed there. media (crossings.MediaScene): photons fly through the scene's media, and those
    the global map's photons scatter in are the volume map.
    """
    maps = Maps(max_radius=search_radius(scene, settings))
    stats, notes = PhotonStats(), []
    if not lights:
        notes.append("no photons traced: the scene has no lights")
        return TracedMaps(maps, stats, notes)

    if settings.global_photons > 0:
        traced = trace_map(GLOBAL, scene, geometry, lights, settings, settings.global_photons, report=report,
                           focus=focus, media=media)
        maps.global_map, s = traced[:2]
        if media is not None:
            maps.volume_map = traced[2]
        if maps.global_map is None:
            return None
        t = time.perf_counter()
        # the first pass's grid is where a render of one pass has it; later passes' lie at random
        shift = (sampling.rng(settings.seed, sampling.STREAM_GRID, 0, settings.pass_index).random(3)
                 if settings.pass_index else None)
        maps.irradiance = IrradianceCache.build(maps.global_map, settings.global_gather, maps.max_radius,
                                                geometry=geometry, shift=shift, bins_from=bins_from)
        if settings.final_gather_rays == 0:
            maps.indirect_irradiance = IrradianceCache.build(maps.global_map, settings.global_gather,
                                                             maps.max_radius, only_indirect=True, geometry=geometry,
                                                             same_bins=maps.irradiance)
        stats.global_map, stats.seconds_irradiance = s, time.perf_counter() - t
        notes.append(_describe(GLOBAL, maps.global_map, s))
        if media is not None:
            scattered = 0 if maps.volume_map is None else len(maps.volume_map)
            notes.append(f"volume map: {scattered:,} photons scattered in the media")
    else:
        notes.append("global map skipped: global_photons is 0")

    targets = specular_targets(scene, geometry)
    if targets is None:
        notes.append("caustic map skipped: no surface in the scene reflects or refracts specularly")
    elif settings.caustic_photons <= 0:
        notes.append("caustic map skipped: caustic_photons is 0")
    else:
        maps.caustic_map, s = trace_map(CAUSTIC, scene, geometry, lights, settings, settings.caustic_photons,
                                        targets=targets, report=report, focus=focus, media=media)[:2]
        if maps.caustic_map is None:
            return None
        maps.caustic_cells = Occupancy(maps.caustic_map, maps.max_radius)
        stats.caustic_map = s
        notes.append(_describe(CAUSTIC, maps.caustic_map, s) + f", aimed at {targets.radii.size} specular object(s)")
    release_freed_memory()   # the builds' temporaries, before the camera pass
    return TracedMaps(maps, stats, notes)


def _describe(kind, photon_map, s):
    rate = s.bounces / s.seconds / 1e6 if s.seconds > 0 else 0.0
    where = (f" ({s.seen:,} where seen, of {s.landed:,} that landed)" if s.landed != s.seen
             else "")
    return (f"{kind} map: {s.emitted:,} photons emitted, {s.stored:,} stored{where} "
            f"({photon_map.nbytes / 2 ** 20:.1f} MiB), {s.bounces:,} bounces in {s.seconds:.2f} s "
            f"({rate:.2f} M bounces/s)")
