"""Run accuracy tests against deliberate defects (tests/defects.py) and print which each one fails.

    ./dev python bench/defects.py                 # every test in CASES against its defects and against none
    ./dev python bench/defects.py --list          # the cases
    ./dev python bench/defects.py -k ring         # the cases whose test id holds "ring"

A test that passes with a defect in place does not hold the claim it makes; one that fails with none is
broken. Each run is a pytest process of its own (the defect is applied as the process starts); the
compiled kernels come from the cache, since a defect changes only Python.
"""

import argparse
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# (test id, the defects it must fail on): the accuracy tests whose claims the rest of the product leans on.
CASES = [
    ("tests/blender/test_against_cycles.py::test_cornell_box_direct_light_matches_cycles",
     ["bright:Direct", "moved:Direct"]),
    ("tests/blender/test_against_cycles.py::test_each_light_has_the_brightness_cycles_gives_it"
     "[disk area light]", ["bright:Direct"]),
    ("tests/blender/test_against_cycles.py::test_cornell_box_combined_matches_cycles",
     ["bright:Indirect", "cosine"]),
    # (a caustic 3% too bright is a third of a percent of the box's light between surfaces, within the
    # noise of Cycles' caustics there: the closed forms of test_full_image.py hold the caustics' brightness)
    ("tests/blender/test_against_cycles.py::test_glass_and_mirror_spheres_terms_match_cycles_passes",
     ["moved:Specular", "bright:Specular"]),
    ("tests/blender/test_against_cycles.py::"
     "test_window_room_direct_light_matches_cycles_and_photons_are_kept_where_seen", ["bright:Direct"]),
    ("tests/blender/test_against_cycles.py::test_window_room_light_between_its_surfaces_is_as_bright_as_measured",
     ["bright:Indirect"]),
    ("tests/blender/test_ring_against_cycles.py", ["bright:Specular", "moved:Specular"]),
    ("tests/blender/test_principled_against_cycles.py::"
     "test_a_rough_coat_over_a_diffuse_base_reflects_as_in_cycles_at_every_angle[0.5-45.0]", ["bright:Specular"]),
    ("tests/blender/test_textures_against_cycles.py::"
     "test_the_textured_box_has_the_direct_light_and_brightness_cycles_gives_it", ["moved:Direct"]),
    ("tests/blender/test_depth_of_field_against_cycles.py::"
     "test_the_bokeh_of_a_ball_out_of_focus_is_the_bladed_oval_cycles_renders", ["moved:Combined"]),
    ("tests/core/test_photons.py::test_white_furnace_photon_map_pass_matches_the_closed_form",
     ["bright:Photon Map"]),
    ("tests/core/test_full_image.py::test_a_flat_mirror_adds_the_light_of_its_mirror_image",
     ["bright:Caustics", "cosine"]),
]


def run(test, defect):
    """(passed, seconds) of `test` with `defect` in place."""
    env = dict(os.environ, PHOTON_MAP_DEFECT=defect,
               PYTHONPATH=os.pathsep.join([os.path.join(ROOT, "tests"), os.environ.get("PYTHONPATH", "")]))
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-p", "defects", "-q", "-x", "-p", "no:cacheprovider",
                           test], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if done.returncode not in (0, 1):
        tail = "\n".join(done.stdout.splitlines()[-15:])
        raise SystemExit(f"{test} with {defect}: pytest exited {done.returncode}\n{tail}")
    return done.returncode == 0, time.perf_counter() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-k", default="", help="only the cases whose test id holds this")
    parser.add_argument("--list", action="store_true", help="print the cases and stop")
    parser.add_argument("--skip-clean", action="store_true", help="do not run each test without a defect")
    args = parser.parse_args(argv)
    cases = [(t, d) for t, d in CASES if args.k in t]
    if args.list:
        for test, defects in cases:
            print(f"{test}: {', '.join(defects)}")
        return 0
    wrong = 0
    for test, defects in cases:
        for defect in ([] if args.skip_clean else ["none"]) + defects:
            passed, seconds = run(test, defect)
            expected = defect == "none"
            verdict = "as it should" if passed == expected else "WRONG"
            wrong += passed != expected
            print(f"{'passes' if passed else 'fails '} {verdict:12} {defect:18} {seconds:6.0f} s  {test}", flush=True)
    print(f"{wrong} of the runs went the wrong way")
    return 1 if wrong else 0


if __name__ == "__main__":
    sys.exit(main())
