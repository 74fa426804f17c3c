"""Photon maps reused between renders: only when nothing they depend on changed; files never stale."""

import json
import os
import shutil
import threading
from dataclasses import replace

import numpy as np
import pytest

from photon_engine.core import Camera, PointLight, SceneBuilder, Settings, render, validate
from photon_engine.core.rays.camera import look_at, perspective
from photon_engine.core.maps.map_cache import FORMAT, MapCache, file_for, load, maps_key, save
from scenes import icosphere, quad

# Without the importance, the maps do not depend on the camera (with it they do, through it alone:
# tests/core/test_importance.py).
SETTINGS = Settings(global_photons=20_000, caustic_photons=20_000, samples=2, final_gather_rays=2, importance=False)


def camera(eye, size=24):
    return Camera(look_at(eye, (0.0, 0.0, 0.5), up=(0.0, 0.0, 1.0)), perspective(np.radians(50.0), size, size),
                  size, size)


def glass_scene(eye=(0.0, -4.0, 3.0), light_at=(0.5, 0.5, 4.0), floor=(0.7, 0.7, 0.7)):
    """A floor, a glass ball above it (so there is a caustic map) and a point light."""
    b = SceneBuilder()
    v, f = quad(4.0)
    b.add_mesh("Floor", v, f, material=b.material("floor", diffuse=floor))
    v, f = icosphere(0.5, (0.0, 0.0, 1.0), subdivisions=2)
    b.add_mesh("Ball", v, f, material=b.material("glass", transmission=(1.0,) * 3, ior=1.5))
    light = PointLight("Lamp", np.array(light_at, float), np.array([300.0] * 3))
    return b.build(camera=camera(eye), lights=[light])


def images_equal(a, b):
    return all(np.array_equal(a.passes[name], b.passes[name]) for name in a.passes)


def test_the_key_ignores_the_camera_and_camera_settings_but_nothing_the_maps_depend_on():
    base = glass_scene()
    key = maps_key(base, SETTINGS)
    assert maps_key(glass_scene(eye=(3.0, -3.0, 2.0)), SETTINGS) == key
    assert maps_key(base, replace(SETTINGS, samples=64, filter_width=2.0, caustic_gather=5)) == key
    changed = [glass_scene(light_at=(0.5, 0.6, 4.0)), glass_scene(floor=(0.7, 0.7, 0.6)),
               replace(base, positions=base.positions * np.float32(1.001)),
               replace(base, world=np.array([0.1, 0.1, 0.1])),
               # the same triangles split into other objects aim caustic photons at other spheres
               replace(base, object_index=np.arange(base.triangle_count, dtype=np.int32) % 2)]
    assert all(maps_key(scene, SETTINGS) != key for scene in changed)
    for name, value in [("global_photons", 20_001), ("caustic_photons", 1), ("global_gather", 50),
                        ("max_radius", 0.5), ("seed", 7), ("pass_index", 1),
                        ("final_gather_rays", 0)]:
        assert maps_key(base, replace(SETTINGS, **{name: value})) != key, name
    # photon paths end by roulette: the camera's bounce limit and the pass count are the camera's
    for name, value in [("max_depth", 3), ("passes", 8), ("time_limit", 5.0)]:
        assert maps_key(base, replace(SETTINGS, **{name: value})) == key, name


def test_a_camera_move_reuses_the_maps_and_renders_what_fresh_maps_give():
    cache = MapCache()
    first = render(glass_scene(), SETTINGS, map_cache=cache)
    assert first.stats.maps_source == "traced"
    moved = glass_scene(eye=(3.0, -3.0, 2.0))
    second = render(moved, SETTINGS, map_cache=cache)
    assert second.stats.maps_source == "memory"
    assert images_equal(second, render(moved, SETTINGS))
    # maps kept between renders do not hold on to a render's Embree scene
    maps = cache.get(first.stats.maps_key)[0]
    assert maps.irradiance.occluder is None and maps.irradiance.walled is not None
    # camera-side settings do not touch the maps either
    assert render(moved, replace(SETTINGS, samples=3), map_cache=cache).stats.maps_source == "memory"


@pytest.mark.parametrize("change", ["light", "material", "photons"])
def test_a_change_to_what_the_maps_depend_on_traces_them_again(change):
    cache = MapCache()
    render(glass_scene(), SETTINGS, map_cache=cache)
    scene, settings = glass_scene(), SETTINGS
    if change == "light":
        scene = glass_scene(light_at=(0.0, 0.5, 4.0))
    elif change == "material":
        scene = glass_scene(floor=(0.7, 0.2, 0.2))
    else:
        settings = replace(SETTINGS, global_photons=25_000)
    again = render(scene, settings, map_cache=cache)
    assert again.stats.maps_source == "traced"
    assert images_equal(again, render(scene, settings))


def test_maps_saved_to_a_file_are_read_by_another_renderer_and_give_the_same_image(tmp_path):
    scene = glass_scene()
    first = render(scene, SETTINGS, map_cache=MapCache(), map_directory=str(tmp_path))
    path = file_for(str(tmp_path), first.stats.maps_key)
    assert os.path.isfile(path)
    assert first.stats.maps.caustic_map.stored > 0 and first.stats.maps.global_map.stored > 0
    # a fresh cache stands for another process or another machine of a farm
    second = render(glass_scene(eye=(3.0, -3.0, 2.0)), SETTINGS, map_cache=MapCache(), map_directory=str(tmp_path))
    assert second.stats.maps_source == "file"
    assert second.stats.maps.global_map.stored == first.stats.maps.global_map.stored
    assert images_equal(second, render(glass_scene(eye=(3.0, -3.0, 2.0)), SETTINGS))


def test_a_stale_or_broken_file_is_never_used(tmp_path):
    directory = str(tmp_path)
    old = render(glass_scene(), SETTINGS, map_cache=MapCache(), map_directory=directory)
    moved_light = glass_scene(light_at=(0.0, 0.5, 4.0))
    new_key = maps_key(validate(moved_light)[0], SETTINGS)   # the key of the scene as rendered
    assert render(moved_light, SETTINGS, map_cache=MapCache()).stats.maps_key == new_key
    # the old maps under the new key's name: the key inside the file is checked, not the name
    shutil.copy(file_for(directory, old.stats.maps_key), file_for(directory, new_key))
    result = render(moved_light, SETTINGS, map_cache=MapCache(), map_directory=directory)
    assert result.stats.maps_source == "traced"
    assert images_equal(result, render(moved_light, SETTINGS))
    # a truncated file: a warning, and the maps are traced again
    with open(file_for(directory, new_key), "r+b") as f:
        f.truncate(100)
    broken = render(moved_light, SETTINGS, map_cache=MapCache(), map_directory=directory)
    assert broken.stats.maps_source == "traced"
    assert any("cannot be read" in w for w in broken.warnings)
    assert images_equal(broken, result)


def test_a_directory_that_cannot_be_written_warns_and_the_render_goes_on(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    cache = MapCache()
    result = render(glass_scene(), SETTINGS, map_cache=cache, map_directory=str(blocker / "maps"))
    assert any("could not be saved" in w for w in result.warnings)
    assert np.all(np.isfinite(result.passes["Combined"]))
    # maps found in memory that cannot be saved either: the same warning, and no tracing again
    again = render(glass_scene(), SETTINGS, map_cache=cache, map_directory=str(blocker / "maps"))
    assert again.stats.maps_source == "memory"
    assert any("could not be saved" in w for w in again.warnings)


def test_the_memory_cache_keeps_the_newest_maps_within_its_budget():
    assert MapCache().budget == 1 << 30          # the README's 1 GiB, which the Blender engine's cache takes
    scenes = [glass_scene(light_at=(0.0, 0.1 * i, 4.0)) for i in range(3)]
    cache = MapCache(entries=2)
    for scene in scenes:
        render(scene, SETTINGS, map_cache=cache)
    assert len(cache) == 2
    assert render(scenes[0], SETTINGS, map_cache=cache).stats.maps_source == "traced"   # the oldest went
    assert render(scenes[2], SETTINGS, map_cache=cache).stats.maps_source == "memory"
    tight = MapCache(entries=5, budget=1)    # room for one set only: the newest stays
    for scene in scenes[:2]:
        render(scene, SETTINGS, map_cache=tight)
    assert len(tight) == 1
    assert render(scenes[1], SETTINGS, map_cache=tight).stats.maps_source == "memory"


def test_maps_in_memory_are_saved_once_saving_is_switched_on_and_files_load_ready(tmp_path):
    cache = MapCache()
    first = render(glass_scene(), SETTINGS, map_cache=cache)
    again = render(glass_scene(), SETTINGS, map_cache=cache, map_directory=str(tmp_path))
    assert again.stats.maps_source == "memory"
    path = file_for(str(tmp_path), first.stats.maps_key)
    assert os.path.isfile(path)
    assert os.stat(path).st_mode & 0o044 == 0o044       # other users (farm machines) can read it
    maps, _, _, source = MapCache().get(first.stats.maps_key, str(tmp_path))
    assert source == "file"
    # the maps come back with their kd-trees, over their own photons
    for m in (maps.global_map, maps.caustic_map):
        np.testing.assert_array_equal(m.tree.points, m.position)


def test_maps_without_final_gathering_survive_a_file(tmp_path):
    settings = replace(SETTINGS, final_gather_rays=0)
    first = render(glass_scene(), settings, map_cache=MapCache(), map_directory=str(tmp_path))
    second = render(glass_scene(), settings, map_cache=MapCache(), map_directory=str(tmp_path))
    assert second.stats.maps_source == "file"
    assert images_equal(first, second)


def test_a_later_pass_precomputed_irradiance_survives_a_file(tmp_path):
    # a later pass's bins are placed by the pass before's photons, and queries none of them serves are
    # estimated over the pass's own map, which the file's cache must find again
    from photon_engine.core.maps.irradiance import IrradianceCache
    from photon_engine.core.maps.map_cache import load, save
    from photon_engine.core.photons.tracing import Maps
    from test_photons import uniform_map
    photons, previous = uniform_map(density=3.0, seed=1), uniform_map(density=3.0, seed=2, n=150)
    cache = IrradianceCache.build(photons, 20, 0.3, bins_from=previous)
    rng = np.random.default_rng(4)
    points = np.stack([rng.uniform(-1, 1, 2000), rng.uniform(-1, 1, 2000), np.zeros(2000)]).astype(np.float32)
    up = np.tile(np.array([[0.0], [0.0], [1.0]], np.float32), (1, 2000))
    before = cache.lookup(points, up, 0.3)
    # (the few photons of the pass before leave some queries to the estimates where they are)
    assert (~cache._lookup(points, up, 0.3)[2]).sum() > 50
    path = str(tmp_path / "maps.npz")
    save(path, "key", Maps(global_map=photons, irradiance=cache, max_radius=0.3), {}, [])
    maps, _, _ = load(path, "key")
    np.testing.assert_array_equal(maps.irradiance.lookup(points, up, 0.3), before)


# --- damaged files and their writing -------------------------------------------------------------------

@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """(the arrays of a file of the glass scene's maps, their key, the image those maps give)."""
    directory = str(tmp_path_factory.mktemp("maps"))
    first = render(glass_scene(), SETTINGS, map_cache=MapCache(), map_directory=directory)
    with np.load(file_for(directory, first.stats.maps_key)) as data:
        arrays = {name: data[name] for name in data.files}
    return arrays, first.stats.maps_key, first


def write_npz(path, arrays):
    with open(path, "wb") as out:
        np.savez(out, **arrays)


def rewritten(change):
    """A writer of a file of the arrays that change(arrays) gives."""
    return lambda arrays, path: write_npz(path, change(arrays))


def replaced(name, value):
    """A writer of a file whose array `name` is value(that array)."""
    return rewritten(lambda arrays: {**arrays, name: value(arrays[name])})


def without(*prefixes):
    """A writer of a file without the arrays whose names start with one of `prefixes`."""
    return rewritten(lambda arrays: {k: v for k, v in arrays.items() if not k.startswith(prefixes)})


def written(data, mode="wb"):
    """A writer of a file that holds `data` alone."""
    return lambda arrays, path: open(path, mode).write(data)


# Ways a file under a key's name can be unusable, and words its warning says.
DAMAGED = {
    "another format": (replaced("format", lambda f: f - 1), f"format {FORMAT - 1}, not {FORMAT}"),
    "empty": (written(b""), "cannot be read"),
    "garbage": (written(bytes(range(256)) * 40), "cannot be read"),
    "text": (written("photon maps\n", "w"), "cannot be read"),
    "another archive": (rewritten(lambda a: {"image": np.zeros((4, 4))}), "not a photon map file"),
    "no meta": (without("meta"), "incomplete"),
    "meta without figures": (replaced("meta", lambda m: np.array(json.dumps({"notes": []}))), "incomplete"),
    "meta not json": (replaced("meta", lambda m: np.array("{stats")), "incomplete"),
    "a map's array missing": (without("global_power"), "incomplete"),
    "a whole map missing": (without("caustic_"), "incomplete"),
    "powers of fewer photons": (replaced("global_power", lambda p: p[:, :-7]), "global_power has the shape"),
    "a flat position table": (replaced("global_position", lambda p: p[:2]), "global_position has the shape"),
    "probes past the photons": (replaced("global_probes", lambda p: p + 10 ** 6), "global_probes point past"),
    "irradiance of fewer bins": (replaced("irradiance_radius", lambda r: r[1:]), "irradiance_radius has the shape"),
}


@pytest.mark.parametrize("damage", list(DAMAGED))
def test_a_damaged_file_is_refused_with_a_reason_naming_it(saved, tmp_path, damage):
    arrays, key, _ = saved
    write, words = DAMAGED[damage]
    path = file_for(str(tmp_path), key)
    write(arrays, path)
    with pytest.raises(ValueError) as refused:
        load(path, key)
    assert path in str(refused.value) and words in str(refused.value), str(refused.value)
    # the cache passes the reason on (the render warns with it and traces the maps again)
    with pytest.raises(ValueError, match="photon_maps_"):
        MapCache().get(key, str(tmp_path))


def test_a_whole_file_rewritten_by_the_test_loads(saved, tmp_path):
    # the damaged files above are written as this one: what refuses them is the damage, not the writing
    arrays, key, _ = saved
    path = file_for(str(tmp_path), key)
    write_npz(path, arrays)
    maps, stats, notes = load(path, key)
    assert len(maps.global_map) == len(arrays["global_power"][0]) and maps.caustic_map is not None
    assert stats["global_emitted"] == SETTINGS.global_photons and notes


def test_a_file_of_another_format_is_named_and_replaced_by_maps_traced_again(saved, tmp_path):
    arrays, key, first = saved
    path = file_for(str(tmp_path), key)
    DAMAGED["another format"][0](arrays, path)
    result = render(glass_scene(), SETTINGS, map_cache=MapCache(), map_directory=str(tmp_path))
    assert result.stats.maps_source == "traced"
    assert any(path in w and f"format {FORMAT - 1}" in w and "tracing the photon maps again" in w
               for w in result.warnings), result.warnings
    assert images_equal(result, first)
    # the file written over it is whole: the next render reads it, with no warning
    again = render(glass_scene(), SETTINGS, map_cache=MapCache(), map_directory=str(tmp_path))
    assert again.stats.maps_source == "file" and not any(path in w for w in again.warnings), again.warnings


def failing_savez(error, written=4096):
    """np.savez that writes `written` bytes of the file, then fails with `error` (a full disk, Ctrl+C)."""
    def savez(out, **arrays):
        out.write(b"PK\x03\x04" + bytes(written - 4))
        out.flush()
        raise error
    return savez


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_write_that_fails_half_way_leaves_no_half_file(saved, tmp_path, monkeypatch, error):
    arrays, key, _ = saved
    directory = str(tmp_path)
    path = file_for(directory, key)
    maps, stats, notes = _whole_maps(arrays, key, tmp_path / "whole")
    monkeypatch.setattr(np, "savez", failing_savez(error))
    with pytest.raises(type(error)):
        save(path, key, maps, stats, notes)
    assert os.listdir(directory) == ["whole"]          # neither a file under the key's name nor its temporary
    # over a whole file, a failed write leaves that file as it was
    monkeypatch.undo()
    save(path, key, maps, stats, notes)
    before = open(path, "rb").read()
    monkeypatch.setattr(np, "savez", failing_savez(error))
    with pytest.raises(type(error)):
        save(path, key, maps, stats, notes)
    assert open(path, "rb").read() == before
    assert sorted(os.listdir(directory)) == sorted(["whole", os.path.basename(path)])


def _whole_maps(arrays, key, folder):
    """The maps, figures and notes of `arrays` read back through a file in `folder`."""
    folder.mkdir()
    path = file_for(str(folder), key)
    write_npz(path, arrays)
    return load(path, key)


def test_a_render_whose_maps_cannot_be_written_warns_and_leaves_no_file(tmp_path, monkeypatch):
    monkeypatch.setattr(np, "savez", failing_savez(OSError(28, "No space left on device")))
    result = render(glass_scene(), SETTINGS, map_cache=MapCache(), map_directory=str(tmp_path))
    assert any("could not be saved" in w and "No space left" in w for w in result.warnings), result.warnings
    assert np.all(np.isfinite(result.passes["Combined"])) and result.passes["Combined"].mean() > 0.0
    assert os.listdir(tmp_path) == []


def test_writers_of_the_same_key_at_once_leave_one_whole_file_and_readers_never_see_part_of_one(saved,
                                                                                               tmp_path):
    arrays, key, _ = saved
    maps, stats, notes = _whole_maps(arrays, key, tmp_path / "whole")
    directory = str(tmp_path / "shared")
    path = file_for(directory, key)
    writes, failures, seen = 8, [], []
    start = threading.Barrier(3)

    def writer(name):
        start.wait()
        try:
            for _ in range(writes):
                save(path, key, maps, {**stats, "writer": name}, notes)
        except BaseException as error:      # (raised in the test's thread below)
            failures.append(error)

    def reader():
        start.wait()
        while any(t.is_alive() for t in writers):
            try:
                found = load(path, key)
            except BaseException as error:
                failures.append(error)
                return
            if found is not None:
                seen.append(found[1]["writer"])

    writers = [threading.Thread(target=writer, args=(name,)) for name in "AB"]
    threads = writers + [threading.Thread(target=reader)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures, failures
    assert seen and set(seen) <= {"A", "B"}
    final = load(path, key)
    assert final[1]["writer"] in "AB" and len(final[0].global_map) == len(maps.global_map)
    assert os.listdir(directory) == [os.path.basename(path)]     # no temporary left behind
