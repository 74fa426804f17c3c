"""Where a render's time goes: seconds inside native calls (Embree, the compiled kernels) and map reads, by phase.

Embree and the compiled kernels (kd-trees, photon estimates, irradiance
lookups, the work at hits) run outside the interpreter with the GIL released; the rest of a
render is our own numpy and Python. The calls that
matter add the seconds they take to process-wide counters (`add`, or the
`timed` context manager); a `Probe` taken at the start of a render reads how
much each counter, and the process's CPU time, grew in each phase of it.

Counters are thread-seconds of CPU time (time.thread_time), not of wall
time: a thread waiting for the interpreter lock after a native call returns,
or for a core the machine gives to another process, adds nothing. Two
threads inside Embree for one second count two. So per phase, with W worker
threads:

    native   = embree + kdtree_build + kdtree_query + shading
    own      = cpu - native              (our numpy and Python)
    idle     = wall x W - cpu            (cores waiting: serial steps, the interpreter lock, other processes)

A kernel called outside the batches runs on numba's own W threads; it counts
its wall time x W.

Counters:
    embree          Embree nearest-hit and occlusion queries
    kdtree_build    kd-tree builds (photon maps, irradiance-cache bins)
    kdtree_query    compiled kd-tree queries, with the estimates and the irradiance lookups made in them
    map_estimate    photon-map density estimates (includes their kd-tree queries)
    map_lookup      precomputed-irradiance lookups (includes their kd-tree fallback queries)
    shading         the compiled work at hits (core/shading.py): surfaces, materials, roulette, next rays
"""

import threading
import time
from contextlib import contextmanager
from dataclasses import astuple, dataclass

_lock = threading.Lock()
_seconds = {}


def add(name, seconds):
    """Add `seconds` to counter `name` (thread-safe)."""
    with _lock:
        _seconds[name] = _seconds.get(name, 0.0) + seconds


@contextmanager
def timed(name, threads=1):
    """Add the time the block takes to counter `name`: the calling thread's CPU time, or with threads > 1
    (a native call that runs on that many threads of its own while the caller waits) its wall time x threads."""
    if threads > 1:
        start = time.perf_counter()
        try:
            yield
        finally:
            add(name, threads * (time.perf_counter() - start))
        return
    start = time.thread_time()
    try:
        yield
    finally:
        add(name, time.thread_time() - start)


def snapshot():
    """The counters' current values: {name: seconds}."""
    with _lock:
        return dict(_seconds)


@dataclass
class PhaseTimes:
    """Seconds one phase of a render took (summed over its passes, with +): its wall-clock time as the
    caller measured it, the process's CPU time, and each counter's thread-seconds."""

    wall: float = 0.0
    cpu: float = 0.0
    embree: float = 0.0
    kdtree_build: float = 0.0
    kdtree_query: float = 0.0
    map_estimate: float = 0.0
    map_lookup: float = 0.0
    shading: float = 0.0

    def __add__(self, other):
        return PhaseTimes(*(a + b for a, b in zip(astuple(self), astuple(other))))

    def as_dict(self, phase):
        """{seconds_<phase>: wall, seconds_<phase>_cpu: cpu, seconds_<phase>_<counter>: seconds}."""
        return {f"seconds_{phase}": self.wall, f"seconds_{phase}_cpu": self.cpu,
                **{f"seconds_{phase}_{name}": getattr(self, name) for name in COUNTERS}}


class Probe:
    """Growth of the counters and of process CPU time between marks.

    probe = Probe(); ...stage one...; photons = probe.mark(); ...stage two...; camera = probe.mark()
    gives each stage's PhaseTimes.
    """

    def __init__(self):
        self._last = (time.process_time(), snapshot())

    def mark(self, wall=0.0):
        """End a phase: its PhaseTimes since the last mark. wall: the phase's wall-clock seconds, which the
        caller measures (the marks also span what the caller does between phases)."""
        cpu, counters = time.process_time(), snapshot()
        cpu0, counters0 = self._last
        self._last = (cpu, counters)
        return PhaseTimes(wall, cpu - cpu0, **{name: counters.get(name, 0.0) - counters0.get(name, 0.0)
                                               for name in COUNTERS})


# the counters, each a field of PhaseTimes
COUNTERS = ("embree", "kdtree_build", "kdtree_query", "map_estimate", "map_lookup", "shading")
NATIVE = ("embree", "kdtree_build", "kdtree_query", "shading")
