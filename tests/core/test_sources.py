"""The core's source digest, which keys the kernel cache and saved photon maps, covers every module in every
subfolder: an edit, a module added or moved there gives compiled kernels and saved maps of their own."""

from photon_engine.core.kernels import sources
from photon_engine.core.maps import map_cache


def _tree(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_digest_changes_with_a_module_in_a_subfolder(tmp_path):
    files = {"__init__.py": "", "maps/__init__.py": "", "maps/estimate.py": "K = 1\n",
             "maps/deeper/kernel.py": "def f():\n    return 1\n"}
    _tree(tmp_path, files)
    first = sources.digest(str(tmp_path))
    assert sources.source_files(str(tmp_path)) == sorted(files)

    (tmp_path / "maps/deeper/kernel.py").write_text("def f():\n    return 2\n")     # an edit two levels down
    edited = sources.digest.__wrapped__(str(tmp_path))
    assert edited != first

    (tmp_path / "maps/deeper/kernel.py").write_text("def f():\n    return 1\n")
    assert sources.digest.__wrapped__(str(tmp_path)) == first                        # the same sources, the same key

    (tmp_path / "maps/deeper/kernel.py").rename(tmp_path / "maps/kernel.py")          # the same text, moved
    assert sources.digest.__wrapped__(str(tmp_path)) != first

    _tree(tmp_path, {"maps/deeper/added.py": ""})                                      # a module added
    assert sources.digest.__wrapped__(str(tmp_path)) not in (first, edited)


def test_the_core_digest_reads_every_package_and_keys_the_saved_maps():
    names = sources.source_files()
    for module in ("rendering/driver.py", "maps/photon_map.py", "kernels/jit.py", "scene/records.py"):
        assert module in names
    assert not any("__pycache__" in name for name in names)
    assert map_cache.CODE == sources.digest()
