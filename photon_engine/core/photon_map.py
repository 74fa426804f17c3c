"""Photon maps: compact storage, the kd-tree, k-nearest gathering, radiance estimates, precomputed irradiance.

A stored photon costs 34 bytes: position and power as float32 triples (24),
the surface normal as three float16 (6), its travel direction as an
octahedral unit vector in two int16 (4). The kd-tree is scipy's cKDTree over
the positions; its queries run on every core (workers=-1).

The estimate of irradiance at x with normal n gathers the k nearest photons
within the maximum radius, keeps those that lie on a surface facing the same
way (normals within NORMAL_COS; a photon's normal is stored on the side it
arrived from, so this also keeps only photons arriving from the front), and
divides their kernel-weighted power by the kernel's exact integral over the
disk:

    E = sum_p w(d_p / r) Phi_p / (pi r^2 c_w),   c_w = integral of w over the unit disk / pi.

The radius r is the distance to the (k+1)-th nearest photon when the map has
that many within the maximum radius, else the maximum radius: for photons of
uniform density the k photons strictly inside the disk then make an unbiased
estimate (with r at the k-th photon, it is biased by k / (k - 1)).
"""

from dataclasses import dataclass

import numpy as np

# Photons count towards an estimate only on surfaces whose normal is within
# about 25 degrees of the query's: photons of a wall meeting the floor at a
# corner lie inside the gather sphere but not on the floor.
NORMAL_COS = 0.9

# Precomputed irradiance is kept at every PRECOMPUTE_STRIDE-th photon of the
# global map (Christensen 1999 used about one in four).
PRECOMPUTE_STRIDE = 4

# The Gaussian kernel's sharpness (Jensen's beta).
GAUSS_BETA = 1.953


# --- unit vectors in 32 bits ------------------------------------------------------

def encode_octahedral(v):
    """Unit vectors (3, n) -> (2, n) int16 (octahedral map; about 1e-4 rad of error)."""
    v = np.asarray(v, np.float64)
    s = np.abs(v).sum(axis=0)
    s = np.where(s > 0.0, s, 1.0)
    x, y, z = v[0] / s, v[1] / s, v[2] / s
    fold_x = (1.0 - np.abs(y)) * np.where(x >= 0.0, 1.0, -1.0)
    fold_y = (1.0 - np.abs(x)) * np.where(y >= 0.0, 1.0, -1.0)
    x, y = np.where(z < 0.0, fold_x, x), np.where(z < 0.0, fold_y, y)
    return np.round(np.stack([x, y]) * 32767.0).astype(np.int16)


def decode_octahedral(e):
    """(2, n) int16 -> unit vectors (3, n) float32."""
    x = e[0].astype(np.float32) / 32767.0
    y = e[1].astype(np.float32) / 32767.0
    z = 1.0 - np.abs(x) - np.abs(y)
    t = np.maximum(-z, 0.0)
    x = x - np.where(x >= 0.0, t, -t)
    y = y - np.where(y >= 0.0, t, -t)
    v = np.stack([x, y, z])
    return v / np.sqrt((v * v).sum(axis=0))


# --- kernels -----------------------------------------------------------------------

def kernel_weights(s, kernel):
    """Weights of photons at relative distance s = d / r in [0, 1] (same dtype as s)."""
    if kernel == "box":
        return np.ones_like(s)
    if kernel == "cone":
        return np.maximum(0.0, 1.0 - s)
    if kernel == "gaussian":
        edge = float(np.exp(-0.5 * GAUSS_BETA))
        return np.maximum(0.0, np.exp((-0.5 * GAUSS_BETA) * s * s) - edge)
    raise ValueError(f"unknown kernel {kernel!r}")


def kernel_norm(kernel):
    """c_w: the kernel's integral over the unit disk divided by pi (exact)."""
    if kernel == "box":
        return 1.0
    if kernel == "cone":
        return 1.0 / 3.0                       # 2 * integral of (1 - s) s ds
    if kernel == "gaussian":
        e = np.exp(-0.5 * GAUSS_BETA)
        return (2.0 / GAUSS_BETA) * (1.0 - e) - e
    raise ValueError(f"unknown kernel {kernel!r}")


# --- the map -------------------------------------------------------------------------

class PhotonMap:
    """Stored photons of one map, structure-of-arrays."""

    BYTES_PER_PHOTON = 34

    # Points per kd-tree query: bounds the (points x k) neighbour arrays to tens of MB.
    QUERY_CHUNK = 1 << 14

    def __init__(self, position, power, direction, normal, emitted):
        self.position = np.ascontiguousarray(position, np.float32)      # (3, n)
        self.power = np.ascontiguousarray(power, np.float32)            # (3, n) W
        self.normal = np.ascontiguousarray(normal, np.float16)          # (3, n) the surface's, on the photon's side
        self.direction = encode_octahedral(direction)                   # (2, n) the way the photon travelled
        self.emitted = int(emitted)                                     # photons emitted for this map
        self._tree = None

    def __len__(self):
        return self.position.shape[1]

    @property
    def nbytes(self):
        return self.position.nbytes + self.power.nbytes + self.direction.nbytes + self.normal.nbytes

    @property
    def tree(self):
        if self._tree is None:
            from scipy.spatial import cKDTree
            self._tree = cKDTree(self.position.T.astype(np.float64), leafsize=16, balanced_tree=False)
        return self._tree

    def nearest(self, points, k, max_radius):
        """The k nearest photons of each point (3, q) within max_radius: (dist (q, k), index (q, k)).

        Missing neighbours have distance inf and index len(self), as scipy returns them.
        """
        dist, index = self.tree.query(np.asarray(points, np.float64).T, k=k, distance_upper_bound=max_radius,
                                      workers=-1)
        return dist.reshape(-1, k), index.reshape(-1, k)

    def irradiance(self, points, normals, k, max_radius, kernel="cone"):
        """Irradiance estimates E (3, q) at points (3, q) on surfaces with unit normals (3, q)."""
        q = points.shape[1]
        out = np.zeros((3, q), np.float32)
        if len(self) == 0 or q == 0:
            return out
        for a in range(0, q, self.QUERY_CHUNK):
            b = min(q, a + self.QUERY_CHUNK)
            out[:, a:b] = self._irradiance(points[:, a:b], np.asarray(normals[:, a:b], np.float32), k, max_radius,
                                           kernel)
        return out

    def _irradiance(self, points, normals, k, max_radius, kernel):
        q = points.shape[1]
        dist, index = self.nearest(points, k + 1, max_radius)
        found = index < len(self)
        radius = np.maximum(np.where(found[:, k], dist[:, k], max_radius), 1e-12)
        use = found[:, :k]
        flat = np.where(use, index[:, :k], 0).ravel()
        agree = np.zeros((q, k), np.float32)
        for axis in range(3):
            agree += np.take(self.normal[axis], flat).reshape(q, k) * normals[axis][:, None]
        w = (kernel_weights((dist[:, :k] / radius[:, None]).astype(np.float32), kernel)
             * (use & (agree > NORMAL_COS)))
        total = np.stack([(np.take(self.power[c], flat).reshape(q, k) * w).sum(axis=1, dtype=np.float64)
                          for c in range(3)])
        return (total / (np.pi * radius ** 2 * kernel_norm(kernel))).astype(np.float32)


@dataclass
class IrradianceCache:
    """Irradiance precomputed at a subset of the global map's photons (Christensen 1999)."""

    position: np.ndarray    # (3, m) float32
    normal: np.ndarray      # (3, m) float32
    irradiance: np.ndarray  # (3, m) float32
    tree: object

    # Among this many nearest cache points, the first whose normal agrees is used.
    CANDIDATES = 4

    @staticmethod
    def build(photon_map, k, max_radius, kernel="cone", stride=PRECOMPUTE_STRIDE):
        from scipy.spatial import cKDTree
        pick = np.arange(0, len(photon_map), stride)
        position = photon_map.position[:, pick]
        normal = photon_map.normal[:, pick].astype(np.float32)
        e = photon_map.irradiance(position, normal, k, max_radius, kernel)
        tree = cKDTree(position.T.astype(np.float64), leafsize=16, balanced_tree=False) if len(pick) else None
        return IrradianceCache(position, normal, e, tree)

    def __len__(self):
        return self.position.shape[1]

    def lookup(self, points, normals, max_radius):
        """Irradiance (3, q) of the nearest cache point on a like-facing surface within max_radius (else 0)."""
        q = points.shape[1]
        if self.tree is None or q == 0:
            return np.zeros((3, q), np.float32)
        c = min(self.CANDIDATES, len(self))
        dist, index = self.tree.query(np.asarray(points, np.float64).T, k=c, distance_upper_bound=max_radius,
                                      workers=-1)
        dist, index = dist.reshape(q, c), index.reshape(q, c)
        found = np.isfinite(dist)
        idx = np.where(found, index, 0)
        agree = (self.normal[:, idx.ravel()].reshape(3, q, c) * np.asarray(normals, np.float32)[:, :, None]).sum(0)
        ok = found & (agree > NORMAL_COS)
        first = np.argmax(ok, axis=1)
        has = ok[np.arange(q), first]
        chosen = idx[np.arange(q), first]
        return np.where(has, self.irradiance[:, chosen], 0.0).astype(np.float32)
