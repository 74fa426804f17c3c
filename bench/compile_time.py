"""The kernels' first compile: every kernel compiled into an empty cache folder, the CPU seconds each took.

    ./dev python bench/compile_time.py [--root CHECKOUT]

What a user waits for once after installing (the first render's "Compiling the render kernels"). Each
kernel is compiled with its examples' arguments, in the order the core defines them (a helper many kernels
share is compiled, and counted, with the first of them); the shader programs' machine is compiled with the
first kernel that holds a program (programs.run_at_points). CPU seconds, not wall: the machine is shared.
--root compiles another checkout's kernels (an older commit's worktree, for a before and after in one
session: run both at once, or one after the other on a quiet machine).
"""

import argparse
import os
import resource
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cpu():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=ROOT, help="the checkout whose kernels to compile")
    parser.add_argument("--top", type=int, default=12, help="how many of the slowest kernels to list")
    args = parser.parse_args()
    os.environ["PHOTON_MAP_CACHE_DIR"] = tempfile.mkdtemp(prefix="photon_map_compile_")
    sys.path.insert(0, os.path.abspath(args.root))

    import photon_engine.core.rendering.driver  # noqa: F401  (imports every kernel module)
    from photon_engine.core.kernels import jit
    from photon_engine.core.kernels.threads import exclusive_kernels

    started, wall = _cpu(), time.perf_counter()
    seconds = []
    with exclusive_kernels():
        for kernel in list(jit.KERNELS):
            if kernel.examples is None:
                continue
            before = _cpu()
            for arguments in kernel.examples():
                kernel.dispatcher(*arguments)
            seconds.append((_cpu() - before, kernel.name))
    total, wall = _cpu() - started, time.perf_counter() - wall
    for spent, name in sorted(seconds, reverse=True)[:args.top]:
        print(f"{spent:7.1f} s  {name}")
    print(f"{args.root}: {len(seconds)} kernels compiled in {total:.1f} s of CPU time ({wall:.1f} s wall)")


if __name__ == "__main__":
    main()
