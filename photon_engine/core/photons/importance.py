"""Where photons matter: the surfaces the camera sees, and those its final gather reaches.

Stage 2 reads the photon maps only near the points its camera paths find: the
caustic map where the camera sees a surface (directly or through mirrors and
glass), the global map there and where a final gather ray from such a point
lands. Before the photons, paths from the camera ("importons", as in Jensen's
and Peter and Pietrek's work, or LuxCore's visibility map) find those points:

- seen: a camera ray, followed through the specular lobes that roulette picks
  as a photon's would be, up to max_depth, marks every surface with a diffuse
  part it meets; roulette's diffuse lobe there sends a gather ray;
- reached: a gather ray, followed through specular lobes as the final gather
  follows it (shading.GATHER_SPECULAR_DEPTH), marks the surfaces it meets.

The marks are kept in a grid over the scene of cells at least the largest
search radius across, per cell 64 bits: one per bin of normals (an 8 x 8
octahedral map of the sphere). An estimate at a point reads photons up to two
radii away (a bin's photons, read at a point up to a radius from the bin),
whose normals lie up to 2 acos(NORMAL_COS) = 52 degrees from the point's
(photon_map.NORMAL_COS): a marked point sets the bits of every normal bin that
reaches within that angle of its normal, in its cell widened by REACH cells.
A photon counts as seen when the cell it lands in holds the bit of its
normal's bin. So the back of a thin wall, whose normal faces the other way,
and the roof over a ceiling are never seen for them, while a curved surface's
photons are seen on every side the camera sees.

The grid is made once per render from every view it is given (the frames of
an animation), and depends on the seed alone.
"""

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from ..rays import sampling
from ..surfaces import shading
from ..kernels import timing
from ..rays.camera import RayGenerator
from ..rays.geometry import FAR
from ..kernels.jit import compiled
from ..surfaces.shading import GATHER_SPECULAR_DEPTH
from ..surfaces.tables import PhotonRays, StoredPhotons, scene_material_table
from .tracing import AUTO_RADIUS_SHARE, search_radius

# Camera paths over all views. In the window room sample, 2^17 of them (0.18 s) mark the landings of all but
# 0.006% of the final gather's rays of an independent run of 2^19, and all of its seen points
# (tests/core/test_importance.py); photons that land where no mark is are still stored now and then
# (aiming.STORE_ELSEWHERE), so that such a miss costs noise, not light.
IMPORTONS = 1 << 17
# A small image pays for fewer: PATHS_PER_PIXEL per pixel of its views, MIN_IMPORTONS at least (2^15 of them
# still mark all but 0.02% of the window room's gather landings).
PATHS_PER_PIXEL = 2
MIN_IMPORTONS = 1 << 15
IMPORTON_BATCH = 1 << 15
# A first look, for a scene whose lights may land where seen nearly all as they are (where_seen): in
# the furnace (a lamp in a closed ball) 2^11 paths already mark every check photon's landing as seen.
FIRST_PATHS = 1 << 12
# The automatic search radius is a share of the size of the box holding the seen points between these
# percentiles along each axis (and of the scene's, whichever is smaller).
SEEN_PERCENTILE = 2.5
# Cells along the scene's longest side at most (64 bits a cell in each of the two grids: 128^3 cells are
# 17 MB each).
MAX_CELLS = 128
# Cells a mark widens to on each side (cells are at least a search radius across: see above); a gather
# ray's landing by one more for every FAR_STEP cells it went, MAX_EXTRA more at most.
REACH = 2
FAR_STEP = 16
MAX_EXTRA = 3
# Normal bins: SIDE x SIDE cells of the octahedral map. A marked normal n marks the bins that reach within
# READ_ANGLE of it: whose middle lies within READ_ANGLE and the bin's own angular radius of n.
SIDE = 8
READ_ANGLE = np.arccos(0.9)     # photon_map.NORMAL_COS


@dataclass
class Importance:
    """Marks in a grid of cubic cells `cell` across from corner `lo` (3,), `shape` (3,) cells: `seen` (what
    the camera sees, through specular chains) and `reached` (that and what the final gather reaches), each
    (nx, ny, nz) uint64 of normal bin bits."""

    lo: np.ndarray
    cell: float
    shape: tuple
    seen: np.ndarray
    reached: np.ndarray
    radius: float = 0.0     # the largest search radius the marks were widened for
    reads: np.ndarray = None  # (nx, ny, nz) float32: camera paths' landings per cell, averaged over 3^3 cells
    paths: int = 0          # camera paths traced
    views: int = 1

    def test(self, points, normals, caustic=False):
        """(n,) bool: whether photons at points (3, n) with normals (3, n) lie where the maps are read (the
        caustic map's `seen`, else `reached`)."""
        bits = self.seen if caustic else self.reached
        out = np.empty(points.shape[1], bool)
        nx, ny, nz = self.shape
        # (a photon pass asks once per bounce: compiled, with no temporaries over the photons)
        _test_kernel(np.ascontiguousarray(points, np.float32), np.ascontiguousarray(normals, np.float32),
                     np.asarray(self.lo, np.float64), float(self.cell), nx, ny, nz, bits.ravel(), out)
        return out

    def cells_of(self, points):
        """(n,) int64: the flat grid cell of each point (3, n), -1 outside the grid."""
        ijk = np.floor((np.asarray(points, np.float64) - self.lo[:, None]) / self.cell).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.array(self.shape)[:, None]), axis=0)
        flat = np.ravel_multi_index(tuple(np.where(inside, ijk, 0)), self.shape)
        return np.where(inside, flat, -1)

    def share(self, caustic=False):
        """The share of the grid's cells with any mark."""
        bits = self.seen if caustic else self.reached
        return float(np.count_nonzero(bits)) / bits.size

    def digest(self):
        h = hashlib.blake2b(digest_size=16)
        # everything the photons depend on: where they are stored, and what the aims learn from
        reads = self.reads if self.reads is not None else np.zeros(0, np.float32)
        for a in (self.lo, np.array([self.cell, self.radius]), self.seen, self.reached, reads):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def describe(self):
        return (f"importance: {self.paths:,} camera paths from {self.views} view(s) mark "
                f"{100 * self.share(True):.1f}% of the scene's cells as seen, {100 * self.share():.1f}% as seen "
                f"or reached by the final gather (cells {self.cell:.3g} across, search radius {self.radius:.3g})")


def normal_bin(normals):
    """(n,) int64: the octahedral bin (0 .. SIDE^2 - 1) of each normal (3, n)."""
    normals = np.ascontiguousarray(normals, np.float64)
    out = np.empty(normals.shape[1], np.int64)
    _normal_bins(normals, out)
    return out


@compiled(inline="always")
def _bin_of(x, y, z):
    """The octahedral bin of the normal (x, y, z) (float64; 0 for one that is not finite)."""
    s = abs(x) + abs(y) + abs(z)
    if not math.isfinite(s):
        return 0
    s = max(s, 1e-300)
    x, y, z = x / s, y / s, z / s
    if z < 0.0:
        # the lower half folded out over the upper one's corners
        x, y = (1.0 - abs(y)) * (-1.0 if x < 0.0 else 1.0), (1.0 - abs(x)) * (-1.0 if y < 0.0 else 1.0)
    i = min(max(int((x + 1.0) * 0.5 * SIDE), 0), SIDE - 1)
    j = min(max(int((y + 1.0) * 0.5 * SIDE), 0), SIDE - 1)
    return i * SIDE + j


@compiled(examples=lambda: [(np.array([[0.0], [0.0], [1.0]]), np.empty(1, np.int64))])
def _normal_bins(normals, out):
    for k in range(normals.shape[1]):
        out[k] = _bin_of(normals[0, k], normals[1, k], normals[2, k])


@compiled(examples=lambda: [(np.zeros((3, 1), np.float32), np.array([[0.0], [0.0], [1.0]], np.float32), np.zeros(3),
                             1.0, 1, 1, 1, np.zeros(1, np.uint64), np.empty(1, bool))])
def _test_kernel(points, normals, lo, cell, nx, ny, nz, bits, out):
    """out (n,) = Importance.test of points, normals (3, n) float32 in the grid from lo (3,) of cells `cell`
    across, (nx, ny, nz) of them, its bits flat (nx x ny x nz,) uint64."""
    for k in range(points.shape[1]):
        i = math.floor((np.float64(points[0, k]) - lo[0]) / cell)
        j = math.floor((np.float64(points[1, k]) - lo[1]) / cell)
        m = math.floor((np.float64(points[2, k]) - lo[2]) / cell)
        # (a point that is not finite compares false, and lies outside)
        if not (0.0 <= i < nx and 0.0 <= j < ny and 0.0 <= m < nz):
            out[k] = False
            continue
        b = _bin_of(np.float64(normals[0, k]), np.float64(normals[1, k]), np.float64(normals[2, k]))
        out[k] = ((bits[(int(i) * ny + int(j)) * nz + int(m)] >> np.uint64(b)) & np.uint64(1)) != 0


def _bins():
    """(middles (3, SIDE^2), angular radii (SIDE^2,)) of the normal bins, from a fine spread of normals."""
    g = (np.arange(64) + 0.5) / 64
    u, v = (a.ravel() for a in np.meshgrid(g, g))
    z = 1.0 - 2.0 * u
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    dense = np.stack([r * np.cos(2.0 * np.pi * v), r * np.sin(2.0 * np.pi * v), z])
    # the octahedral cells' corners and edges too, where a bin reaches farthest
    e = np.linspace(-1.0, 1.0, 33)
    x, y = (a.ravel() for a in np.meshgrid(e, e))
    for sign in (1.0, -1.0):
        zz = sign * (1.0 - np.abs(x) - np.abs(y))
        upper = zz >= 0.0 if sign > 0 else zz < 0.0
        xx = np.where(upper, x, 0.0)
        yy = np.where(upper, y, 0.0)
        if sign < 0:
            # folded back: the lower half of the map
            xx = np.where(zz < 0.0, (1.0 - np.abs(y)) * np.sign(x), xx)
            yy = np.where(zz < 0.0, (1.0 - np.abs(x)) * np.sign(y), yy)
            zz = np.where(zz < 0.0, zz, 0.0)
        dense = np.concatenate([dense, np.stack([xx, yy, zz])], axis=1)
    dense = dense[:, np.abs(dense).sum(axis=0) > 1e-9]
    dense = dense / np.linalg.norm(dense, axis=0)
    which = normal_bin(dense)
    middles = np.stack([np.bincount(which, weights=dense[c], minlength=SIDE * SIDE) for c in range(3)])
    middles /= np.maximum(np.linalg.norm(middles, axis=0), 1e-300)
    cos = (dense * middles[:, which]).sum(axis=0)
    radii = np.zeros(SIDE * SIDE)
    np.maximum.at(radii, which, np.arccos(np.clip(cos, -1.0, 1.0)))
    return middles, radii


def _reaching():
    """(SIDE^2,) uint64: for each normal bin, the bits of the bins holding a normal within READ_ANGLE of
    one of its own (their middles within READ_ANGLE and both radii)."""
    middles, radii = _bins()
    angle = np.arccos(np.clip(middles.T @ middles, -1.0, 1.0))
    near = angle <= READ_ANGLE + radii[:, None] + radii[None, :] + 1e-6
    weights = np.left_shift(np.uint64(1), np.arange(SIDE * SIDE, dtype=np.uint64))
    return np.bitwise_or.reduce(np.where(near, weights[None, :], np.uint64(0)), axis=1)


_REACHING = _reaching()


def grid_for(scene, radius):
    """(lo, cell, shape) of the importance grid over `scene` for the largest search radius `radius`."""
    lo, hi = scene.bounds()
    span = float(np.max(hi - lo))
    cell = max(float(radius), span / MAX_CELLS, 1e-6 * max(span, 1.0))
    pad = REACH + 1
    lo = lo - pad * cell
    shape = tuple(int(s) for s in np.ceil((hi - lo) / cell).astype(np.int64) + pad + 1)
    return lo, cell, shape


def mark(points, normals, lo, cell, shape):
    """The grid's bits (shape) uint64 set where points (3, n) with normals (3, n) lie, before widening."""
    size = int(np.prod(shape))
    bits = np.zeros(size, np.uint64)
    if points.shape[1] == 0:
        return bits.reshape(shape)
    # each cell's distinct normal bins once, then their bits
    key = np.unique(_clipped_cells(points, lo, cell, shape) * (SIDE * SIDE) + normal_bin(normals))
    np.bitwise_or.at(bits, key // (SIDE * SIDE), _REACHING[key % (SIDE * SIDE)])
    return bits.reshape(shape)


def _clipped_cells(points, lo, cell, shape):
    """(n,) the flat cell of each point (3, n), those outside the grid taken into its nearest cell (the
    camera paths' points lie within the scene's bounds, which the grid holds)."""
    ijk = np.clip(np.floor((np.asarray(points, np.float64) - lo[:, None]) / cell).astype(np.int64), 0,
                  np.array(shape)[:, None] - 1)
    return np.ravel_multi_index(tuple(ijk), shape)


def widen(bits, reach=REACH):
    """bits (nx, ny, nz) with every cell's bits also set in the cells up to `reach` away along each axis."""
    return spread(bits, reach, range(3), np.bitwise_or)


def spread(grid, reach, axes, combine):
    """grid with each cell's value combined (np.bitwise_or, np.add) into the cells up to `reach` away along
    each of `axes` in turn (nothing comes from outside the grid): a box of 2 reach + 1 cells a side."""
    out = grid.copy()
    for axis in axes:
        acc = out.copy()
        for s in range(1, min(reach, out.shape[axis] - 1) + 1):
            lead = [slice(None)] * out.ndim
            lag = [slice(None)] * out.ndim
            lead[axis], lag[axis] = slice(s, None), slice(None, -s)
            for to, source in ((tuple(lead), tuple(lag)), (tuple(lag), tuple(lead))):
                view = acc[to]
                combine(view, out[source], out=view)
        out = acc
    return out


def build(scene, geometry, settings, views=None, paths=None):
    """The Importance of `scene` seen from `views` (scene Cameras; default the scene's camera), from `paths`
    camera paths shared among them (default: path_count's). Its `radius` is the largest search radius:
    settings.max_radius, or with 0 a share (photons.AUTO_RADIUS_SHARE) of the size of what the camera sees,
    at most that share of the scene's."""
    views = list(views) if views else [scene.camera]
    paths = path_count(views) if paths is None else int(paths)
    tables = scene_material_table(scene)
    per_view = max(1, -(-paths // len(views)))
    seen_points, reached_points = [], []
    batch = 0
    for view in views:
        generator = RayGenerator(view)
        for start in range(0, per_view, IMPORTON_BATCH):
            n = min(IMPORTON_BATCH, per_view - start)
            rng = sampling.rng(settings.seed, sampling.STREAM_IMPORTANCE, batch)
            batch += 1
            x, y = _raster(rng, n, view.width, view.height)
            lens = rng.random((2, n)).astype(np.float32) if generator.has_lens else None
            rays = generator.rays(x.astype(np.float32), y.astype(np.float32), lens)
            o = np.ascontiguousarray(rays.origins.T, np.float32)
            d = np.ascontiguousarray(rays.directions.T, np.float32)
            seen, _, (go, gd) = _walk(geometry, tables, scene.material_index, o, d,
                                      rays.tmax.astype(np.float32), settings.max_depth, rng, gather=True)
            reached, start, _ = _walk(geometry, tables, scene.material_index, go, gd,
                                      np.full(len(go), FAR, np.float32), GATHER_SPECULAR_DEPTH, rng, gather=False)
            seen_points.append(seen)
            # how far each gather ray went: the farther, the sparser its kind land
            reached_points.append(reached + (np.sqrt(((reached[0] - go[start].T) ** 2).sum(axis=0)),))
    seen = _joined(seen_points)
    reached = _joined(reached_points)
    distance = np.concatenate([p[2] for p in reached_points]) if reached_points else np.zeros(0)
    radius = search_radius(scene, settings)
    if settings.max_radius <= 0.0 and seen[0].shape[1]:
        # what the camera sees, without the few points far out (a ground seen to the horizon)
        lo, hi = np.percentile(seen[0], [SEEN_PERCENTILE, 100.0 - SEEN_PERCENTILE], axis=1)
        radius = min(radius, max(AUTO_RADIUS_SHARE * 0.5 * float(np.linalg.norm(hi - lo)), 1e-3 * radius))
    lo, cell, shape = grid_for(scene, radius)
    seen_bits = widen(mark(*seen, lo, cell, shape))
    reached_bits = seen_bits.copy()
    # a gather ray's landing is widened the more the farther it went: one cell more for every FAR_STEP
    # cells, so that the sparse landings of long rays (a ground seen through a window) still join up
    extra = np.minimum((distance / (FAR_STEP * cell)).astype(np.int64), MAX_EXTRA)
    for more in np.unique(extra):
        at = np.flatnonzero(extra == more)
        reached_bits |= widen(mark(reached[0][:, at], reached[1][:, at], lo, cell, shape), REACH + int(more))
    reads = _box_mean(_counts(np.concatenate([seen[0], reached[0]], axis=1), lo, cell, shape))
    return Importance(lo, cell, shape, seen_bits, reached_bits, radius=radius, reads=reads,
                      paths=per_view * len(views), views=len(views))


def path_count(views):
    """The camera paths an importance over `views` traces: PATHS_PER_PIXEL per pixel of them all, between
    MIN_IMPORTONS and IMPORTONS."""
    pixels = sum(int(view.width) * int(view.height) for view in views)
    return int(min(IMPORTONS, max(MIN_IMPORTONS, PATHS_PER_PIXEL * pixels)))


def _counts(points, lo, cell, shape):
    """(shape) float32: how many of points (3, n) lie in each cell."""
    size = int(np.prod(shape))
    if points.shape[1] == 0:
        return np.zeros(shape, np.float32)
    return np.bincount(_clipped_cells(points, lo, cell, shape), minlength=size).astype(np.float32).reshape(shape)


def _box_mean(grid):
    """The mean over each cell's 3 x 3 x 3 neighbourhood (zero outside the grid)."""
    return spread(grid.astype(np.float32), 1, range(3), np.add) / np.float32(27.0)


def _joined(parts):
    points = np.concatenate([p[0] for p in parts], axis=1) if parts else np.zeros((3, 0), np.float32)
    normals = np.concatenate([p[1] for p in parts], axis=1) if parts else np.zeros((3, 0), np.float32)
    return points, normals


def _raster(rng, n, width, height):
    """n raster positions spread evenly over the image: one in each cell of a jittered grid of about n cells
    of the image's shape, the rest at random."""
    gx = min(n, max(1, int(np.sqrt(n * width / height))))
    gy = max(1, n // gx)
    i = np.arange(gx * gy)
    u = rng.random((2, n))
    x = np.empty(n)
    y = np.empty(n)
    x[:gx * gy] = (i % gx + u[0, :gx * gy]) * (width / gx)
    y[:gx * gy] = (i // gx + u[1, :gx * gy]) * (height / gy)
    x[gx * gy:] = u[0, gx * gy:] * width
    y[gx * gy:] = u[1, gx * gy:] * height
    return np.minimum(x, np.nextafter(width, 0)), np.minimum(y, np.nextafter(height, 0))


def _walk(geometry, tables, material_index, o, d, tmax, max_depth, rng, gather):
    """Follow rays (rows o, d (n, 3), first tmax (n,)) through the specular lobes roulette picks, up to
    max_depth bounces: ((points, normals) (3, k) of the surfaces with a diffuse part they met, the ray (k,)
    each came from, (origins, directions) rows of the rays that roulette sent on diffusely (gather=True;
    else none are sent))."""
    g = geometry.tables
    n = len(o)
    power = np.ones((n, 3), np.float32)
    bounced = np.zeros(n, bool)
    ids = np.arange(n, dtype=np.int32)
    next_o, next_d, next_power = np.empty_like(o), np.empty_like(d), np.empty_like(power)
    next_bounced, next_ids = np.empty_like(bounced), np.empty_like(ids)
    points, normals, starts, sent_o, sent_d = [], [], [], [], []
    for depth in range(max_depth + 1):
        if n == 0:
            break
        hits = geometry.intersect_rows(o[:n], d[:n], tmax[:n] if depth == 0 else np.full(n, FAR, np.float32))
        u = sampling.uniform(rng, 4, n)
        kept = [np.empty((3, n), np.float32) for _ in range(4)] + [np.empty(n, bool), np.empty(n, np.int32)]
        with timing.timed("shading"):
            alive, count = shading.photon_bounce(
                g, tables, material_index, hits, PhotonRays(o[:n], d[:n], power[:n], bounced[:n], ids[:n]), u, True,
                not gather, depth == max_depth and not gather,
                PhotonRays(next_o, next_d, next_power, next_bounced, next_ids), StoredPhotons(*kept))
        points.append(kept[0][:, :count])
        normals.append(kept[3][:, :count])
        starts.append(kept[5][:count].copy())
        # the rays that went on diffusely are gather rays; the rest went on specularly
        diffuse = next_bounced[:alive]
        if gather and np.any(diffuse):
            sent_o.append(next_o[:alive][diffuse])
            sent_d.append(next_d[:alive][diffuse])
        on = np.flatnonzero(~diffuse)
        n = len(on)
        o, d = np.ascontiguousarray(next_o[on]), np.ascontiguousarray(next_d[on])
        ids = np.ascontiguousarray(next_ids[on])
        next_ids = np.empty_like(ids)
        power[:n] = 1.0
        next_o, next_d = np.empty_like(o), np.empty_like(d)
    rows = lambda parts: np.concatenate(parts) if parts else np.zeros((0, 3), np.float32)
    columns = lambda parts: np.concatenate(parts, axis=1) if parts else np.zeros((3, 0), np.float32)
    return ((columns(points), columns(normals)), np.concatenate(starts) if starts else np.zeros(0, np.int32),
            (np.ascontiguousarray(rows(sent_o)), np.ascontiguousarray(rows(sent_d))))
