"""Embree 4 through its C API: a two-level scene (world triangles plus instances of prototype meshes) and
numba kernels that trace rays through it with the GIL released.

embreex (which the rest of the engine uses) builds one flat triangle mesh; a scatter of many copies of a mesh
must then be flattened into world triangles. Here the library embreex bundles is called directly (ctypes to
build the scenes, compiled kernels to trace), so that a prototype is built once and placed by instances.

The scene is built from ONE table of triangles (positions (nv, 3), triangles (nt, 3)):

- `world` = (first, count): triangles already in world space, the top-level scene's triangle geometry;
- `prototypes`: (first, count) ranges of the same table, each its own Embree scene of one triangle geometry;
- `instances`: the prototype of each instance and its (3, 4) world-from-local matrix.

A hit is reported as one int64 `prim`:

- -1: a miss;
- world.first + primID: a world triangle (an index into the table);
- (k + 1) * nt + prototypes[p].first + primID: triangle prototypes[p].first + primID of the table, seen
  through instance k (of prototype p). prim % nt is the table's triangle, prim // nt - 1 the instance.

The flat case (all triangles in `world`, no instances) is built as embreex builds its scene (robust scene
flag, default build quality, a 16-byte vertex stride, rays with tnear 0, mask 0xFFFFFFFF, time 0, flags 0),
so its hits are embreex's bit for bit.

Kernels are cached across processes (jit.compiled), so no address is compiled in: the C functions'
addresses and the scene's handle are passed to them as integers and called through `_call`.
"""

import ctypes
import ctypes.util
import glob
import os
import threading

import numpy as np

from ..kernels import native
from ..kernels.jit import compiled

# --- Embree 4's public headers (include/embree4/*.h) ---------------------------------------------------------

RTC_INVALID_GEOMETRY_ID = 0xFFFFFFFF
RTC_GEOMETRY_TYPE_TRIANGLE = 0           # rtcore_geometry.h: enum RTCGeometryType
RTC_GEOMETRY_TYPE_INSTANCE = 121
RTC_BUFFER_TYPE_INDEX = 0                # rtcore_buffer.h: enum RTCBufferType
RTC_BUFFER_TYPE_VERTEX = 1
RTC_FORMAT_UINT3 = 0x5003                # rtcore_common.h: enum RTCFormat (RTC_FORMAT_UINT = 0x5001, ...)
RTC_FORMAT_FLOAT3 = 0x9003               # (RTC_FORMAT_FLOAT = 0x9001, ...)
RTC_FORMAT_FLOAT3X4_ROW_MAJOR = 0x9134
RTC_SCENE_FLAG_ROBUST = 1 << 2           # rtcore_scene.h: enum RTCSceneFlags (embreex's default)
RTC_DEVICE_PROPERTY_VERSION = 0          # rtcore_device.h: enum RTCDeviceProperty
ERRORS = {0: "RTC_ERROR_NONE", 1: "RTC_ERROR_UNKNOWN", 2: "RTC_ERROR_INVALID_ARGUMENT",
          3: "RTC_ERROR_INVALID_OPERATION", 4: "RTC_ERROR_OUT_OF_MEMORY", 5: "RTC_ERROR_UNSUPPORTED_CPU",
          6: "RTC_ERROR_CANCELLED"}

# The ray record, as 32-bit words (rtcore_ray.h). RTCRay (16-aligned, 48 bytes): org_x, org_y, org_z, tnear,
# dir_x, dir_y, dir_z, time, tfar, mask, id, flags. RTCHit (16-aligned) at byte 48: Ng_x, Ng_y, Ng_z, u, v,
# primID, geomID, instID[RTC_MAX_INSTANCE_LEVEL_COUNT] and, where the library is built with instance arrays,
# instPrimID[...]: 36 or 40 bytes, padded to 48. RTCRayHit: 96 bytes. The record kept on the kernels' stack
# has room for 128 bytes (a library built with two instance levels needs 104), aligned to 16.
ORG, TNEAR, DIR, TIME, TFAR, MASK, RAY_ID, FLAGS = 0, 3, 4, 7, 8, 9, 10, 11
NG, U, V, PRIM_ID, GEOM_ID, INST_ID = 12, 15, 16, 17, 18, 19
RECORD_WORDS = 32
RECORD_ALIGN = 16

_FUNCTIONS = {
    # name: (result, arguments)
    "rtcNewDevice": (ctypes.c_void_p, [ctypes.c_char_p]),
    "rtcReleaseDevice": (None, [ctypes.c_void_p]),
    "rtcGetDeviceError": (ctypes.c_int, [ctypes.c_void_p]),
    "rtcGetDeviceProperty": (ctypes.c_ssize_t, [ctypes.c_void_p, ctypes.c_int]),
    "rtcSetDeviceErrorFunction": (None, [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]),
    "rtcSetDeviceMemoryMonitorFunction": (None, [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]),
    "rtcNewScene": (ctypes.c_void_p, [ctypes.c_void_p]),
    "rtcSetSceneFlags": (None, [ctypes.c_void_p, ctypes.c_int]),
    "rtcCommitScene": (None, [ctypes.c_void_p]),
    "rtcReleaseScene": (None, [ctypes.c_void_p]),
    "rtcNewGeometry": (ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_int]),
    "rtcSetSharedGeometryBuffer": (None, [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint, ctypes.c_int,
                                          ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_size_t]),
    "rtcSetGeometryInstancedScene": (None, [ctypes.c_void_p, ctypes.c_void_p]),
    "rtcSetGeometryTransform": (None, [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_void_p]),
    "rtcCommitGeometry": (None, [ctypes.c_void_p]),
    "rtcAttachGeometry": (ctypes.c_uint, [ctypes.c_void_p, ctypes.c_void_p]),
    "rtcReleaseGeometry": (None, [ctypes.c_void_p]),
    "rtcIntersect1": (None, [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]),
    "rtcOccluded1": (None, [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]),
}

# void (*RTCErrorFunction)(void* userPtr, enum RTCError code, const char* str)
_ERROR_FUNCTION = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p)
# bool (*RTCMemoryMonitorFunction)(void* ptr, ssize_t bytes, bool post)
_MEMORY_FUNCTION = ctypes.CFUNCTYPE(ctypes.c_bool, ctypes.c_void_p, ctypes.c_ssize_t, ctypes.c_bool)


def library_path():
    """The path of the Embree 4 library embreex bundles (loaded first, by importing embreex's modules).

    Wheels keep it beside the package: embreex.libs/ (Linux's auditwheel, Windows' delvewheel),
    embreex/.dylibs/ (macOS's delocate), or the package folder itself."""
    rtcore_scene, _ = native.embree()
    package = os.path.dirname(os.path.abspath(rtcore_scene.__file__))
    parent = os.path.dirname(package)
    folders = [os.path.join(parent, "embreex.libs"), os.path.join(package, ".dylibs"), package,
               os.path.join(parent, ".dylibs")]
    for folder in folders:
        found = sorted(p for p in glob.glob(os.path.join(folder, "*embree4*"))
                       if os.path.isfile(p) and (".so" in p or p.endswith((".dylib", ".dll"))))
        if found:
            return found[0]
    found = ctypes.util.find_library("embree4")
    if found:
        return found
    raise OSError(f"no Embree 4 library found near embreex ({package})")


class _Library:
    """The bound C functions and the addresses the kernels call."""

    def __init__(self):
        self.path = library_path()
        # the library embreex loaded already: the same handle, its symbols kept local
        self.dll = ctypes.CDLL(self.path)
        for name, (result, arguments) in _FUNCTIONS.items():
            function = getattr(self.dll, name)
            function.restype = result
            function.argtypes = arguments
            setattr(self, name, function)
        self.intersect_address = ctypes.cast(self.dll.rtcIntersect1, ctypes.c_void_p).value
        self.occluded_address = ctypes.cast(self.dll.rtcOccluded1, ctypes.c_void_p).value


_library = []


def library():
    """The Embree library's bindings, loaded at the first call."""
    if not _library:
        _library.append(_Library())
    return _library[0]


class EmbreeError(RuntimeError):
    pass


# --- compiled calls ----------------------------------------------------------------------------------------

def _record_factory():
    """An intrinsic: the ray record on the kernel's stack, as (float32 view, uint32 view, address), both views
    RECORD_WORDS long over the same RECORD_ALIGN-aligned bytes (zeroed once, at the function's entry)."""
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array
    f32 = types.Array(types.float32, 1, "C")
    u32 = types.Array(types.uint32, 1, "C")

    @intrinsic
    def record(typingctx):
        def codegen(context, builder, signature, args):
            word = ir.IntType(32)
            data = cgutils.alloca_once(builder, ir.ArrayType(word, RECORD_WORDS))
            data.align = RECORD_ALIGN
            count = context.get_constant(types.intp, RECORD_WORDS)
            item = context.get_constant(types.intp, 4)
            views = []
            for kind, element in ((f32, ir.FloatType()), (u32, word)):
                view = make_array(kind)(context, builder)
                populate_array(view, data=builder.bitcast(data, element.as_pointer()),
                               shape=cgutils.pack_array(builder, [count]),
                               strides=cgutils.pack_array(builder, [item]), itemsize=item, meminfo=None)
                views.append(view._getvalue())
            address = builder.ptrtoint(data, context.get_value_type(types.intp))
            return context.make_tuple(builder, signature.return_type, views + [address])
        return types.Tuple([f32, u32, types.intp])(), codegen
    return record


def _call_factory():
    """An intrinsic: function(scene, record, NULL) for a C function void f(void*, void*, void*) at the integer
    address `function` (rtcIntersect1, rtcOccluded1), scene and record integer addresses too."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def call(typingctx, function, scene, record):
        def codegen(context, builder, signature, args):
            pointer = ir.IntType(8).as_pointer()
            kind = ir.FunctionType(ir.VoidType(), [pointer, pointer, pointer])
            callee = builder.inttoptr(args[0], kind.as_pointer())
            builder.call(callee, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer),
                                  ir.Constant(pointer, None)])
            return context.get_dummy_value()
        return types.void(types.intp, types.intp, types.intp), codegen
    return call


_record = _record_factory()
_call = _call_factory()


@compiled(inline="always")
def _start(f, w, origins, directions, tmax, i):
    f[ORG] = origins[i, 0]
    f[ORG + 1] = origins[i, 1]
    f[ORG + 2] = origins[i, 2]
    f[TNEAR] = 0.0
    f[DIR] = directions[i, 0]
    f[DIR + 1] = directions[i, 1]
    f[DIR + 2] = directions[i, 2]
    f[TIME] = 0.0
    f[TFAR] = tmax[i]
    w[MASK] = 0xFFFFFFFF
    w[RAY_ID] = 0
    w[FLAGS] = 0


def _intersect_examples():
    rows, row = np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
    return [(0, 0, rows, rows, row, np.zeros(1, np.int64), np.zeros(0, np.int64), row, row.copy(), row.copy())]


@compiled(examples=_intersect_examples)
def intersect_rows(function, scene, origins, directions, tmax, base, prim, t, u, v):
    """Nearest hits of rays (origins, directions (n, 3) float32, tmax (n,) float32) through rtcIntersect1 at
    the address `function` in the scene at `scene`: prim (n,) int64 base[top] + primID, where top is the
    hit's top-level geometry (its instID, or its geomID outside any instance), -1 for a miss; t (n,) the hit's
    tfar (tmax at a miss); u, v (n,) its barycentrics (0 at a miss)."""
    f, w, address = _record()
    for i in range(origins.shape[0]):
        _start(f, w, origins, directions, tmax, i)
        w[PRIM_ID] = RTC_INVALID_GEOMETRY_ID
        w[GEOM_ID] = RTC_INVALID_GEOMETRY_ID
        w[INST_ID] = RTC_INVALID_GEOMETRY_ID
        _call(function, scene, address)
        t[i] = f[TFAR]
        if w[GEOM_ID] == RTC_INVALID_GEOMETRY_ID:
            prim[i] = -1
            u[i] = 0.0
            v[i] = 0.0
        else:
            top = w[INST_ID] if w[INST_ID] != RTC_INVALID_GEOMETRY_ID else w[GEOM_ID]
            prim[i] = base[top] + np.int64(w[PRIM_ID])
            u[i] = f[U]
            v[i] = f[V]


def _occluded_examples():
    rows, row = np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
    return [(0, 0, rows, rows, row, np.zeros(0, np.bool_))]


@compiled(examples=_occluded_examples)
def occluded_rows(function, scene, origins, directions, tmax, blocked):
    """blocked (n,) bool: whether anything lies on each ray within (0, tmax), through rtcOccluded1 at the
    address `function` (Embree 4 sets tfar to -inf where it does)."""
    f, w, address = _record()
    for i in range(origins.shape[0]):
        _start(f, w, origins, directions, tmax, i)
        _call(function, scene, address)
        blocked[i] = f[TFAR] < 0.0


@compiled()
def _record_address():
    """The address of the stack record (for the alignment test)."""
    f, w, address = _record()
    return address


# --- scenes -------------------------------------------------------------------------------------------------

class Scene:
    """A two-level Embree scene over one table of triangles (see the module's docstring), committed when
    made; close() (or garbage collection) releases it.

    positions (nv, 3) and triangles (nt, 3) (indices into positions); world = (first, count) a range of the
    table in world space; prototypes [(first, count), ...] ranges of the table in their own space; instances
    (prototype (ni,) ints, matrices (ni, 3, 4) world from local). memory=True counts the bytes Embree's
    device allocates (`embree_bytes`, through its memory monitor: slows the build)."""

    def __init__(self, positions, triangles, world=None, prototypes=(), instances=None, memory=False):
        lib = self._lib = library()
        self._positions = np.ascontiguousarray(positions, np.float32).reshape(-1, 3)
        self._triangles = np.ascontiguousarray(triangles, np.int32).reshape(-1, 3)
        nt = self.triangle_count = len(self._triangles)
        nv = len(self._positions)
        if nt and (self._triangles.min() < 0 or self._triangles.max() >= nv):
            raise ValueError("triangle indices outside the positions")
        # Embree's vertex buffer: 16-byte rows (x, y, z, 0) as embreex makes them, so that a 16-byte load of
        # the last vertex stays inside the buffer.
        self._vertices = np.zeros((nv, 4), np.float32)
        self._vertices[:, :3] = self._positions
        self.world = _range(world if world is not None else (0, 0), nt)
        self.prototypes = [_range(p, nt) for p in prototypes]
        if instances is None:
            prototype, matrices = np.zeros(0, np.int32), np.zeros((0, 3, 4), np.float32)
        else:
            prototype, matrices = instances
        self.instance_prototype = np.ascontiguousarray(prototype, np.int32).reshape(-1)
        self._matrices = np.ascontiguousarray(matrices, np.float32).reshape(-1, 3, 4)
        ni = self.instance_count = len(self.instance_prototype)
        if len(self._matrices) != ni:
            raise ValueError("one matrix per instance")
        if ni and (self.instance_prototype.min() < 0 or self.instance_prototype.max() >= len(self.prototypes)):
            raise ValueError("instance of a prototype that is not there")
        self._buffers = []            # arrays Embree reads in place, kept alive with the scene
        self._device = self._scene = None
        self._prototype_scenes = []
        self.embree_bytes = 0
        self._memory_lock = threading.Lock()
        self._messages = []
        self._error_function = _ERROR_FUNCTION(self._on_error)
        self._memory_function = _MEMORY_FUNCTION(self._on_memory) if memory else None

        self._device = lib.rtcNewDevice(None)
        if not self._device:
            raise EmbreeError("rtcNewDevice failed")
        lib.rtcSetDeviceErrorFunction(self._device, ctypes.cast(self._error_function, ctypes.c_void_p), None)
        if memory:
            lib.rtcSetDeviceMemoryMonitorFunction(self._device, ctypes.cast(self._memory_function, ctypes.c_void_p),
                                                  None)
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self):
        lib = self._lib
        nt = self.triangle_count
        for first, count in self.prototypes:
            scene = self._new_scene()
            self._prototype_scenes.append(scene)
            self._attach_triangles(scene, first, count)
            lib.rtcCommitScene(scene)
            self._check("committing a prototype")
        self._scene = self._new_scene()
        top = []                       # the base of each top-level geometry's prims, by geomID
        if self.world[1]:
            geom_id = self._attach_triangles(self._scene, *self.world)
            top.append((geom_id, self.world[0]))
        firsts = np.array([first for first, count in self.prototypes], np.int64)
        for k in range(self.instance_count):
            p = int(self.instance_prototype[k])
            geometry = lib.rtcNewGeometry(self._device, RTC_GEOMETRY_TYPE_INSTANCE)
            self._check("making an instance", geometry)
            lib.rtcSetGeometryInstancedScene(geometry, self._prototype_scenes[p])
            lib.rtcSetGeometryTransform(geometry, 0, RTC_FORMAT_FLOAT3X4_ROW_MAJOR,
                                        self._matrices[k].ctypes.data)
            lib.rtcCommitGeometry(geometry)
            geom_id = lib.rtcAttachGeometry(self._scene, geometry)
            lib.rtcReleaseGeometry(geometry)
            self._check("attaching an instance")
            top.append((geom_id, (k + 1) * nt + int(firsts[p])))
        lib.rtcCommitScene(self._scene)
        self._check("committing the scene")
        self._base = np.zeros(max((g for g, _ in top), default=-1) + 1, np.int64)
        for geom_id, base in top:
            self._base[geom_id] = base
        if len(self._base) == 0:
            self._base = np.zeros(1, np.int64)

    def _new_scene(self):
        scene = self._lib.rtcNewScene(self._device)
        self._check("making a scene", scene)
        self._lib.rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST)
        return scene

    def _attach_triangles(self, scene, first, count):
        """One triangle geometry of the table's triangles [first, first + count) attached to scene: its geomID.
        Its buffers are views of the vertices it uses and its triangles' indices made relative to them."""
        lib = self._lib
        geometry = lib.rtcNewGeometry(self._device, RTC_GEOMETRY_TYPE_TRIANGLE)
        self._check("making a triangle geometry", geometry)
        if count:
            corners = self._triangles[first:first + count]
            low, high = int(corners.min()), int(corners.max())
            indices = (corners - low).astype(np.uint32)
            self._buffers.append(indices)
            lib.rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                           self._vertices.ctypes.data, 16 * low, 16, high - low + 1)
            lib.rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           indices.ctypes.data, 0, 12, count)
            self._check("setting a triangle geometry's buffers")
        lib.rtcCommitGeometry(geometry)
        geom_id = lib.rtcAttachGeometry(scene, geometry)
        lib.rtcReleaseGeometry(geometry)
        self._check("attaching a triangle geometry")
        return geom_id

    def _on_error(self, user, code, message):
        self._messages.append(f"{ERRORS.get(code, code)}: {message.decode(errors='replace') if message else ''}")

    def _on_memory(self, user, count, post):
        with self._memory_lock:
            self.embree_bytes += count
        return True

    def _check(self, doing, handle=True):
        code = self._lib.rtcGetDeviceError(self._device)
        if code or not handle:
            said = "; ".join(self._messages) or ERRORS.get(code, str(code))
            raise EmbreeError(f"Embree failed {doing}: {said}")

    @property
    def version(self):
        """Embree's version as the library reports it (40400 for 4.4.0)."""
        return int(self._lib.rtcGetDeviceProperty(self._device, RTC_DEVICE_PROPERTY_VERSION))

    @property
    def handle(self):
        """The committed top-level scene's RTCScene, as an integer (for the kernels)."""
        if not self._scene:
            raise EmbreeError("the scene is closed")
        return self._scene

    @property
    def base(self):
        """(top-level geometries,) int64: the prim of primID 0 of each top-level geomID (the kernels' table)."""
        return self._base

    def intersect(self, origins, directions, tmax=None):
        """Nearest hits of rays origins, directions (n, 3) (float32 rows), tmax None (unbounded), a number or
        (n,): (prim (n,) int64, t, u, v (n,) float32), prim as the module's docstring says (-1: a miss, t is
        then tmax and u, v are 0). Traces on the calling thread with the GIL released."""
        o, d, t = _rows(origins, directions, tmax)
        n = len(o)
        prim = np.empty(n, np.int64)
        u, v = np.empty(n, np.float32), np.empty(n, np.float32)
        tfar = np.empty(n, np.float32)
        intersect_rows(self._lib.intersect_address, self.handle, o, d, t, self._base, prim, tfar, u, v)
        return prim, tfar, u, v

    def occluded(self, origins, directions, tmax=None):
        """(n,) bool: whether anything lies on each ray within (0, tmax) (arguments as intersect's)."""
        o, d, t = _rows(origins, directions, tmax)
        blocked = np.empty(len(o), np.bool_)
        occluded_rows(self._lib.occluded_address, self.handle, o, d, t, blocked)
        return blocked

    def close(self):
        """Release the Embree scenes and device (the buffers they read go with the object)."""
        lib = self._lib
        if self._scene:
            lib.rtcReleaseScene(self._scene)
            self._scene = None
        for scene in self._prototype_scenes:
            lib.rtcReleaseScene(scene)
        self._prototype_scenes = []
        if self._device:
            lib.rtcReleaseDevice(self._device)
            self._device = None

    def __del__(self):
        if getattr(self, "_lib", None) is not None:
            self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _range(r, nt):
    first, count = int(r[0]), int(r[1])
    if first < 0 or count < 0 or first + count > nt:
        raise ValueError(f"triangle range {first}, {count} outside the table of {nt}")
    return first, count


def _rows(origins, directions, tmax):
    o = np.ascontiguousarray(origins, np.float32).reshape(-1, 3)
    d = np.ascontiguousarray(directions, np.float32).reshape(-1, 3)
    if len(d) != len(o):
        raise ValueError("one direction per origin")
    if tmax is None:
        t = np.full(len(o), np.inf, np.float32)
    else:
        t = np.ascontiguousarray(np.broadcast_to(np.asarray(tmax, np.float32), (len(o),)))
    return o, d, t
