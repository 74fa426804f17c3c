"""Threads: batches of work side by side on the cores, and Embree chunks when the caller is alone.

embreex and most numpy loops release the GIL, so threads use every core.
Work is cut into batches whose random numbers depend only on the batch
index; `run_batches` runs them on one thread per core. Inside a batch,
Embree queries run on the batch's own thread (the cores are already busy);
called from anywhere else, a large query is cut into chunks for the pool.
"""

import os
import threading
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from contextlib import contextmanager

from . import jit, timing

def _workers():
    """Threads to use: PHOTON_MAP_THREADS if set, else the cores."""
    text = os.environ.get("PHOTON_MAP_THREADS", "")
    try:
        return max(1, int(text)) if text else max(1, os.cpu_count() or 1)
    except ValueError:
        return max(1, os.cpu_count() or 1)


WORKERS = _workers()

_local = threading.local()
_pools = {}
_pools_lock = threading.Lock()


def set_threads(count):
    """Use `count` threads from now on (batches, Embree chunks and parallel kernels); returns the count before.
    The image does not depend on it: every batch draws from its own random stream."""
    global WORKERS
    before, WORKERS = WORKERS, max(1, int(count))
    with _pools_lock:
        pools = list(_pools.values())
        _pools.clear()
    for pool in pools:
        pool.shutdown(wait=True)
    return before


def _pool(kind):
    with _pools_lock:
        if kind not in _pools:
            _pools[kind] = ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix=f"photon-{kind}")
        return _pools[kind]


def inside_batch():
    """True on a thread that runs a batch: its queries should not fan out again."""
    return getattr(_local, "in_batch", False)


# One parallel kernel at a time in the process: numba's threads serve one launch at a time (its simplest
# threading layer aborts the process on two), and two renders at once (a preview beside a render) would
# only share the same cores.
_parallel_kernel = threading.Lock()


@contextmanager
def compiled_call(counter):
    """A block that runs a compiled kernel: yields the threads it may use and adds its time to the timing
    counter `counter`. Every worker (numba's own threads, while this thread waits) when the caller is not a
    batch thread (the cores are busy with batches there) and no other parallel kernel is running; else 1."""
    held = WORKERS > 1 and not inside_batch() and _parallel_kernel.acquire(blocking=False)
    threads = WORKERS if held else 1
    try:
        if held:
            jit.use_threads(threads)
        with timing.timed(counter, threads):
            yield threads
    finally:
        if held:
            _parallel_kernel.release()


@contextmanager
def exclusive_kernels():
    """A block that launches parallel kernels itself (warm-up): it waits for the parallel slot."""
    with _parallel_kernel:
        yield


def map_chunks(fn, count):
    """[fn(i) for i in range(count)] on the chunk pool (or inline inside a batch)."""
    if count == 1 or inside_batch() or WORKERS == 1:
        return [fn(i) for i in range(count)]
    return list(_pool("chunks").map(fn, range(count)))


def run_batches(fn, count, done=None):
    """Run fn(b) for b in range(count), WORKERS at a time; done(b, result) is called as each ends.

    done may return False to stop: batches not yet started are dropped and
    the function returns False (the ones running finish first). Results are
    handed to `done` on the calling thread, so it may write shared buffers.
    """
    def marked(b):
        _local.in_batch = True
        try:
            return fn(b)
        finally:
            _local.in_batch = False

    if WORKERS == 1 or count <= 1:
        for b in range(count):
            result = marked(b)
            if done is not None and done(b, result) is False:
                return False
        return True

    pool = _pool("batches")
    pending = {}
    next_batch = 0
    # Keep a little more than one batch per worker queued, so no core idles
    # while the calling thread handles a finished batch.
    window = 2 * WORKERS
    try:
        while next_batch < count or pending:
            while next_batch < count and len(pending) < window:
                pending[pool.submit(marked, next_batch)] = next_batch
                next_batch += 1
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                b = pending.pop(future)
                result = future.result()   # a batch's exception is raised here
                if done is not None and done(b, result) is False:
                    return False
        return True
    finally:
        # stopped, failed or done: nothing of this call runs on after it returns
        for future in pending:
            future.cancel()
        wait(pending)
