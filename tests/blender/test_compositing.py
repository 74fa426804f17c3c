"""The compositing sample: Blender's compositor recombines the engine's passes, and its output is that recombination."""

import os

import numpy as np
import pytest

import blend
import make_samples
from conftest import ROOT
from photon_engine.blender import compat
from photon_engine.core.rendering import film

pytestmark = pytest.mark.blender

SAMPLE = os.path.join(ROOT, "sample_blends", "compositing.blend")


def recombined(passes):
    """The sample's compositor in numpy, adding in the compositor's order, in float32."""
    gain = np.float32(make_samples.CAUSTICS_GAIN)
    tint = np.asarray(make_samples.INDIRECT_TINT, np.float32)
    return (passes["Emission"] + passes["Direct"] + passes["Specular"]
            + passes["Caustics"] * gain + passes["Indirect"] * tint)


@pytest.fixture(scope="module")
def render(bpy, tmp_path_factory):
    """Render the sample as saved; ({pass: (h, w, c)}, the EXR's Composite layer, the Render Result saved as an EXR)."""
    out = tmp_path_factory.mktemp("compositing")
    if bpy.app.version >= (5, 0, 0):
        bpy.ops.wm.open_mainfile(filepath=SAMPLE, load_ui=False)
        scene = bpy.context.scene
    else:  # the file is written by Blender 5.0, which older versions cannot read: build it from its script
        scene = make_samples.compositing()
    tree = compat.compositor_tree(scene, create=False)
    assert tree is not None and scene.render.use_compositing, "the sample has no compositor"
    # A multilayer EXR holds the view layer's passes and, beside them, the composite.
    passes = blend.render_passes(bpy, scene, out / "passes.exr")
    composite = film.passes_from_channels(film.read_exr(out / "passes.exr"), layer="Composite")["Combined"]
    # The Render Result as a plain float EXR: the image a single-layer output file gets.
    image = scene.render.image_settings
    if hasattr(image, "media_type"):  # Blender 5.0
        image.media_type = "IMAGE"
    image.file_format = "OPEN_EXR"
    image.color_mode = "RGBA"
    image.color_depth = "32"
    bpy.data.images["Render Result"].save_render(str(out / "result.exr"), scene=scene)
    channels = film.read_exr(out / "result.exr")
    result = np.stack([channels[c] for c in "RGBA"], axis=-1)
    return passes, composite, result


def test_the_composite_is_the_recombination_of_the_passes(render):
    passes, composite, result = render
    assert composite.shape == result.shape == (128, 128, 4)
    assert np.all(np.isfinite(composite))
    # Float EXRs hold scene-linear values whatever the view transform, so the
    # compositor's arithmetic is compared as it is, to float32 rounding.
    np.testing.assert_allclose(composite[..., :3], recombined(passes), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(result, composite)


def test_the_composite_differs_from_combined_by_the_boost_and_the_tint(render):
    passes, composite, _ = render
    combined = passes["Combined"][..., :3]
    difference = composite[..., :3] - combined
    # The glass sphere's caustic on the floor: a patch where the composite is
    # far brighter than Combined.
    lit = passes["Caustics"].mean(axis=-1) > 0.5
    assert lit.sum() >= 20, "the sample shows no caustic"
    assert np.median(difference[lit].mean(axis=-1) / combined[lit].mean(axis=-1)) > 0.3
    # Per channel, composite - Combined = (gain - 1) x Caustics + (tint - 1) x Indirect:
    # the two coefficients by least squares over every pixel.
    for c in range(3):
        terms = np.stack([passes["Caustics"][..., c].ravel(), passes["Indirect"][..., c].ravel()], axis=1)
        fit = np.linalg.lstsq(terms.astype(np.float64), difference[..., c].ravel().astype(np.float64), rcond=None)[0]
        want = (make_samples.CAUSTICS_GAIN - 1.0, make_samples.INDIRECT_TINT[c] - 1.0)
        np.testing.assert_allclose(fit, want, atol=1e-4, err_msg=f"channel {'RGB'[c]}")
