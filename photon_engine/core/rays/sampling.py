"""Random streams, vector helpers, and the warps from uniform numbers to directions and shapes, with pdfs.

Batches of vectors are structure-of-arrays of shape (3, n): each coordinate is
one contiguous row, so numpy's loops run the length of the batch (an (n, 3)
layout makes every broadcast loop three elements long, several times slower).
Warps take arrays of uniform numbers in [0, 1) and keep their dtype; pdfs are
per unit solid angle (directions) or per unit area (shapes).
"""

import numpy as np

# Stream identifiers: each phase draws from its own family of generators, so
# adding samples to one phase never shifts the random numbers of another.
STREAM_CAMERA = 0
STREAM_PHOTONS = 1
STREAM_CAUSTIC = 2
STREAM_GRID = 3      # where a progressive pass's irradiance grid lies
STREAM_IMPORTANCE = 4    # the camera paths that find where photons matter (importance.py)
STREAM_PILOT = 5         # the photons that teach the lights where to aim (aiming.py)
STREAM_CHECK = 6         # the few photons that tell whether a light lands where seen nearly all (aiming.py)


def rng(seed, stream, index, pass_index=0):
    """The generator for batch `index` of `stream` in pass `pass_index` of a progressive render: independent
    of threads and batch order (the first pass's are those of a render of one pass)."""
    key = (int(stream), int(index)) + ((int(pass_index),) if pass_index else ())
    sequence = np.random.SeedSequence(entropy=int(seed) & 0xFFFFFFFFFFFFFFFF, spawn_key=key)
    return np.random.Generator(np.random.PCG64(sequence))


def uniform(rng_, k, n):
    """(k, n) float32 uniform numbers in [0, 1)."""
    return rng_.random((k, n), dtype=np.float32)


# --- vectors (3, n) --------------------------------------------------------------

def dot(a, b):
    """Column-wise dot product of (3, n) arrays (either may be a (3, 1) constant)."""
    return np.einsum("ij,ij->j", *np.broadcast_arrays(a, b))


def cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def length(v):
    return np.sqrt(dot(v, v))


def normalize(v):
    """Unit columns of v; zero columns stay zero."""
    n = length(v)
    return v * (1.0 / np.where(n > 0.0, n, np.inf)).astype(v.dtype)


def abs_max(v):
    """Largest absolute coordinate of each column."""
    return np.maximum(np.maximum(np.abs(v[0]), np.abs(v[1])), np.abs(v[2]))


def take_columns(table, index):
    """Columns `index` of a (c, m) table, as a (c, k) array (row by row: twice as fast as take on axis 1)."""
    out = np.empty((table.shape[0], len(index)), table.dtype)
    for row in range(table.shape[0]):
        np.take(table[row], index, out=out[row])
    return out


def put_columns(dst, where, src):
    """dst[:, where] = src for a (c, n) dst, where a boolean mask (n,) or distinct indices, row by row."""
    for row in range(dst.shape[0]):
        dst[row][where] = src[row]


def transform(matrix, v):
    """matrix (r, 3) times every column of v (3, n).

    einsum rather than a BLAS product: OpenBLAS serialises concurrent calls
    from our batch threads, which costs more than the product itself.
    """
    return np.einsum("ij,jn->in", np.asarray(matrix, dtype=v.dtype), v)


def column(v, dtype=np.float32):
    """A (3,) constant as a (3, 1) column that broadcasts over a batch."""
    return np.asarray(v, dtype=dtype).reshape(3, 1)


def orthonormal_basis(n):
    """Two unit tangents (t, b) with (t, b, n) right-handed, for unit normals n of shape (3, m).

    Branchless construction of Duff et al. (2017): continuous except at one
    point, no normalisation needed.
    """
    sign = np.where(n[2] >= 0.0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    t = np.stack([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    bt = np.stack([b, sign + n[1] * n[1] * a, -n[1]])
    return t, bt


def to_world(local, n):
    """Rotate local directions (3, m) (z along n) into world space; n (3, m) unit."""
    t, b = orthonormal_basis(n)
    return local[0] * t + local[1] * b + local[2] * n


# --- directions --------------------------------------------------------------------

def uniform_sphere(u1, u2):
    """Uniform direction on the unit sphere; pdf 1 / (4 pi)."""
    z = 1.0 - 2.0 * u1
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = (2.0 * np.pi) * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), z])


def sphere_by_rejection(rng_, n):
    """The article's point-light emission: points of the cube [-1, 1]^3 kept inside the unit ball, normalised.

    Returns (3, n) uniform directions. About 52% of candidates survive, so
    candidates are drawn in rounds of twice the shortfall.
    """
    out = np.empty((3, n))
    filled = 0
    while filled < n:
        want = max(64, 2 * (n - filled))
        p = rng_.uniform(-1.0, 1.0, size=(3, want))
        r2 = dot(p, p)
        # Points very near the centre have no reliable direction; leaving out
        # that ball of radius 1e-6 does not change the distribution.
        keep = p[:, (r2 <= 1.0) & (r2 > 1e-12)]
        take = min(keep.shape[1], n - filled)
        out[:, filled:filled + take] = normalize(keep[:, :take])
        filled += take
    return out


def cosine_hemisphere(u1, u2):
    """Cosine-distributed direction around +z (Malley's method); pdf cos(theta) / pi."""
    d = uniform_disk(u1, u2)
    z = np.sqrt(np.maximum(0.0, 1.0 - d[0] * d[0] - d[1] * d[1]))
    return np.stack([d[0], d[1], z])


def uniform_cone(u1, u2, cos_max):
    """Uniform direction in the cone around +z with half-angle acos(cos_max); pdf 1 / (2 pi (1 - cos_max))."""
    z = 1.0 - u1 * (1.0 - cos_max)
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = (2.0 * np.pi) * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), z])


# --- shapes ------------------------------------------------------------------------

def uniform_disk(u1, u2):
    """Uniform point (2, n) on the unit disk, by polar coordinates r = sqrt(u1), phi = 2 pi u2; pdf 1 / pi.

    (The concentric map keeps strata apart, which only matters for stratified
    numbers; with independent ones the polar map is four times cheaper.)
    """
    r = np.sqrt(u1)
    phi = (2.0 * np.pi) * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi)])


def uniform_triangle(u1, u2):
    """Barycentric (b1, b2) uniform over a triangle (the square-root map); pdf 1 / area."""
    s = np.sqrt(u1)
    return 1.0 - s, u2 * s
