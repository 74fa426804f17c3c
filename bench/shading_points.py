"""The cost of a shading point by material: a constant Principled BSDF, one whose Base Color an image gives,
and one whose Base Color, Roughness and bump a procedural graph of about 15 nodes gives (shader programs).

    ./dev python bench/shading_points.py [--hits 200000] [--repeat 5]

Each material is put on a plane that rays from above meet at random points; the camera pass's shading
kernel (surfaces.shading.surfaces: the surface, d / s / t and roughness at each hit) runs over the hits on
one thread, and the best of the runs is printed per material in ns per hit, with the ratio to the constant
Principled measured in the same run.

    ./dev python bench/shading_points.py --render [--size 96] [--repeat 3]

The whole of a shading point instead: the Cornell box sample rendered at the defaults on one thread, every
surface's material swapped for the constant Principled, then for the procedural one (its lights kept), and
the best render's seconds (the photons', the camera pass's with its final gather, the total) printed for
each, with their ratios. The two materials reflect different amounts of light, so the photons' paths differ
a little in length; the camera pass shades the same points.

    ./dev python bench/shading_points.py --cycles [--size 96] [--repeat 3]

The same two Cornell boxes rendered by Cycles on one CPU thread (no adaptive sampling, no denoising) at 16
and 256 samples, best of the runs: what each material costs Cycles per sample (the slope between the two,
which leaves out the fixed cost of a render) and the ratio of the two.

    ./dev python bench/shading_points.py --cycles-plane [--size 96] [--repeat 3]

What one evaluation of each material costs Cycles: the plane above filling an orthographic camera's view,
no lights, a black world and no bounces, so that a sample is one camera ray and one evaluation of the
material's graph (its bump's included) at the hit; rendered by Cycles on one CPU thread at 16 and 256
samples, the slope per sample over the pixels is the cost of a camera ray and a shading point, and the
procedural material's slope less the constant one's is what its nodes cost Cycles per evaluation, to set
beside this kernel's figure for the same material (the default mode).
"""

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def _principled(bpy, name):
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    return material, tree, next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")


def procedural(bpy):
    """A Principled BSDF whose Base Color, Roughness and Normal come from 15 nodes: coordinates through a
    Mapping into a Noise and a Voronoi texture, mixed, through a Color Ramp; the roughness from the noise
    through a Map Range; a bump from the Voronoi distance."""
    material, tree, bsdf = _principled(bpy, "Procedural")
    nodes, links = tree.nodes, tree.links
    coordinates = nodes.new("ShaderNodeTexCoord")
    mapping = nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (3.0, 3.0, 3.0)
    links.new(coordinates.outputs["Object"], mapping.inputs["Vector"])
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Detail"].default_value = 4.0
    links.new(mapping.outputs[0], noise.inputs["Vector"])
    voronoi = nodes.new("ShaderNodeTexVoronoi")
    links.new(mapping.outputs[0], voronoi.inputs["Vector"])
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    mix.inputs[0].default_value = 0.5
    links.new(noise.outputs["Color"], mix.inputs[6])
    links.new(voronoi.outputs["Color"], mix.inputs[7])
    ramp = nodes.new("ShaderNodeValToRGB")
    links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    tint = nodes.new("ShaderNodeMix")
    tint.data_type = "RGBA"
    tint.blend_type = "OVERLAY"
    links.new(ramp.outputs["Color"], tint.inputs[6])
    links.new(mix.outputs[2], tint.inputs[7])
    hsv = nodes.new("ShaderNodeHueSaturation")
    links.new(tint.outputs[2], hsv.inputs["Color"])
    links.new(hsv.outputs["Color"], bsdf.inputs["Base Color"])
    rough = nodes.new("ShaderNodeMapRange")
    links.new(noise.outputs["Fac"], rough.inputs[0])
    rough.inputs[3].default_value = 0.2
    rough.inputs[4].default_value = 0.7
    links.new(rough.outputs[0], bsdf.inputs["Roughness"])
    scaled = nodes.new("ShaderNodeMath")
    scaled.operation = "MULTIPLY"
    links.new(voronoi.outputs["Distance"], scaled.inputs[0])
    scaled.inputs[1].default_value = 0.5
    power = nodes.new("ShaderNodeMath")
    power.operation = "POWER"
    links.new(scaled.outputs[0], power.inputs[0])
    power.inputs[1].default_value = 2.0
    clamp = nodes.new("ShaderNodeClamp")
    links.new(power.outputs[0], clamp.inputs[0])
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Distance"].default_value = 0.05
    links.new(clamp.outputs[0], bump.inputs["Height"])
    links.new(bump.outputs[0], bsdf.inputs["Normal"])
    return material


def imaged(bpy):
    material, tree, bsdf = _principled(bpy, "Image")
    image = bpy.data.images.new("Checks", 256, 256, float_buffer=False)
    pixels = np.indices((256, 256)).sum(axis=0) % 2
    image.pixels.foreach_set(np.repeat(pixels.ravel().astype(np.float32), 4))
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    return material


MATERIALS = (("constant Principled", lambda bpy: _principled(bpy, "Constant")[0]),
             ("procedural, 15 nodes", procedural))


def _box_with(bpy, make, size):
    """The Cornell box sample at size x size with every surface but the lamp's made of make(bpy)."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "cornell_box.blend"))
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    material = make(bpy)
    for obj in scene.objects:
        if obj.type == "MESH" and obj.data.materials:
            for slot in obj.material_slots:
                tree = slot.material.node_tree if slot.material is not None else None
                if tree is None or not any(n.type == "EMISSION" for n in tree.nodes):
                    slot.material = material
    return scene


def _cycles_seconds(bpy, scene_with, make, args):
    """{samples: the best of args.repeat renders' seconds} for Cycles on scene_with(bpy, make, args.size) at 16
    and 256 samples, on one CPU thread, no adaptive sampling, no denoising."""
    import tempfile
    seconds = {}
    for samples in (16, 256):
        scene = scene_with(bpy, make, args.size)
        scene.render.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = samples
        scene.cycles.use_adaptive_sampling = False
        scene.cycles.use_denoising = False
        scene.render.threads_mode = "FIXED"
        scene.render.threads = 1
        scene.render.filepath = os.path.join(tempfile.mkdtemp(), "cycles.png")
        best = float("inf")
        for _ in range(args.repeat):
            start = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            best = min(best, time.perf_counter() - start)
        seconds[samples] = best
    return seconds


def cycles_ratio(bpy, args):
    """Cycles' seconds per sample for the Cornell box with each material on every surface (--cycles)."""
    slopes = {}
    for name, make in MATERIALS:
        seconds = _cycles_seconds(bpy, _box_with, make, args)
        slopes[name] = (seconds[256] - seconds[16]) / 240.0
        base = slopes[MATERIALS[0][0]]
        print(f"Cycles, {name}: {seconds[16]:.2f} s at 16 samples, {seconds[256]:.2f} s at 256: "
              f"{slopes[name] * 1e3:.1f} ms a sample ({slopes[name] / base:.2f}x), {args.size} x {args.size}, "
              f"one thread, best of {args.repeat}")


def _plane_with(bpy, make, size):
    """The plane of the default mode, made of make(bpy), filling an orthographic camera's view from above;
    no lights, a black world, no bounces."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    bpy.context.object.data.materials.append(make(bpy))
    bpy.ops.object.camera_add(location=(0.0, 0.0, 5.0))
    camera = bpy.context.object
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = 1.9
    scene.camera = camera
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    scene.cycles.max_bounces = 0
    return scene


def cycles_plane(bpy, args):
    """Cycles' cost of one evaluation of each material at a camera ray's hit (--cycles-plane)."""
    slopes = {}
    for name, make in MATERIALS:
        seconds = _cycles_seconds(bpy, _plane_with, make, args)
        slopes[name] = (seconds[256] - seconds[16]) / 240.0 / args.size ** 2
        print(f"Cycles, {name} on the plane: {seconds[16]:.2f} s at 16 samples, {seconds[256]:.2f} s at 256: "
              f"{slopes[name] * 1e9:.0f} ns a camera ray and its shading point, {args.size} x {args.size}, one "
              f"thread, best of {args.repeat}")
    nodes = slopes[MATERIALS[1][0]] - slopes[MATERIALS[0][0]]
    print(f"Cycles, the procedural material's nodes: {nodes * 1e9:.0f} ns an evaluation")


def render_ratio(bpy, args):
    """The Cornell box's render seconds with each material on every surface (--render)."""
    from photon_engine.core import render
    from photon_engine.blender import export, properties
    results = {}
    for name, make in MATERIALS:
        scene = _box_with(bpy, make, args.size)
        core_scene, _ = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get(), bake=False)
        settings = properties.to_settings(scene)
        best = None
        for _ in range(args.repeat + 1):       # the first run compiles or loads the kernels
            stats = render(core_scene, settings).stats.as_dict()
            if best is None or stats["seconds_total"] < best["seconds_total"]:
                best = stats
        results[name] = best
        base = results["constant Principled"]
        print(f"{name}: render {best['seconds_total']:.2f} s ({best['seconds_total'] / base['seconds_total']:.2f}x), "
              f"photons {best.get('seconds_photons') or 0.0:.2f} s, camera pass {best['seconds_camera']:.2f} s "
              f"({best['seconds_camera'] / base['seconds_camera']:.2f}x), {args.size} x {args.size}, one thread, "
              f"best of {args.repeat}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hits", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--render", action="store_true", help="the Cornell box rendered with each material")
    parser.add_argument("--cycles", action="store_true", help="the Cornell box rendered by Cycles with each")
    parser.add_argument("--cycles-plane", action="store_true",
                        help="what one evaluation of each material costs Cycles, on the plane")
    parser.add_argument("--size", type=int, default=96, help="the render's size in pixels (--render)")
    args = parser.parse_args()

    import bpy
    import photon_engine
    from photon_engine.blender import export
    from photon_engine.core import validate
    from photon_engine.core.kernels import threads
    from photon_engine.core.rays.geometry import Geometry
    from photon_engine.core.surfaces import shading
    from photon_engine.core.surfaces.tables import Surfaces, scene_material_table

    photon_engine.register()
    threads.set_threads(1)
    if args.render:
        render_ratio(bpy, args)
        return
    if args.cycles:
        cycles_ratio(bpy, args)
        return
    if args.cycles_plane:
        cycles_plane(bpy, args)
        return
    results = {}
    for name, make in (("constant Principled", lambda: _principled(bpy, "Constant")[0]), ("image", lambda: imaged(bpy)),
                       ("procedural, 15 nodes", lambda: procedural(bpy))):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        material = make()
        bpy.ops.mesh.primitive_plane_add(size=2.0)
        plane = bpy.context.object
        plane.data.materials.append(material)
        bpy.ops.object.camera_add(location=(0.0, 0.0, 5.0))
        bpy.context.scene.camera = bpy.context.object
        scene, warnings = export.scene_from_depsgraph(bpy.context.evaluated_depsgraph_get(), bake=False)
        scene, more = validate(scene)
        if warnings or more:
            print(f"{name}: {warnings + more}")
        geometry = Geometry(scene.positions, scene.triangles, scene.corner_normals)
        rng = np.random.default_rng(1)
        n = args.hits
        origins = np.stack([rng.uniform(-0.99, 0.99, n), rng.uniform(-0.99, 0.99, n), np.ones(n)], 1).astype(np.float32)
        directions = np.tile(np.array([[0.0, 0.0, -1.0]], np.float32), (n, 1))
        hits = geometry.intersect(origins.T, directions.T, np.full(n, 10.0, np.float32))
        idx = np.flatnonzero(hits.hit).astype(np.int64)
        k = len(idx)
        out = Surfaces(*(np.empty((3, k), np.float32) for _ in range(3)), np.empty(k, bool), np.empty(k, np.int32),
                       *(np.empty((3, k), np.float32) for _ in range(3)), np.empty(k, np.float32))
        table = scene_material_table(scene)
        d = np.ascontiguousarray(directions.T)
        kinds = np.zeros(n, np.int64)
        best = float("inf")
        for _ in range(args.repeat + 1):       # the first run compiles or loads the kernel
            start = time.perf_counter()
            try:
                shading.surfaces(geometry.tables, table, scene.material_index, hits, d, idx, kinds, out)
            except TypeError:       # (the kernel before shader programs, for comparisons: no ray kinds)
                shading.surfaces(geometry.tables, table, scene.material_index, hits, d, idx, out)
            best = min(best, time.perf_counter() - start)
        results[name] = best / k * 1e9
        base = results["constant Principled"]
        print(f"{name}: {results[name]:.0f} ns per shading point ({results[name] / base:.2f}x the constant "
              f"Principled), {k:,} hits, best of {args.repeat}")


if __name__ == "__main__":
    main()
