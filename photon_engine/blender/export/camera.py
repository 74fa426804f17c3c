"""The scene's camera -> the core Camera: its projection, depth of field, and its views across an animation's
frames; the rendered size."""

from dataclasses import replace

import numpy as np

from ...core.scene.records import Camera
from .matrices import matrix_of


def render_size(scene):
    """Rendered width and height in pixels, with the resolution percentage applied."""
    r = scene.render
    scale = r.resolution_percentage / 100.0
    return max(1, int(r.resolution_x * scale)), max(1, int(r.resolution_y * scale))


def animation_views(scene, frames):
    """{frame: core Camera} of the scene's camera at each of `frames`, each frame evaluated in turn
    (scene.frame_set, so on Blender's main thread only); the scene is left at the frame it was at. A frame
    without a camera is left out."""
    current, subframe = scene.frame_current, scene.frame_subframe
    # the scene's own view layer's depsgraph (the context's may be another scene's)
    depsgraph = scene.view_layers[0].depsgraph
    views = {}
    try:
        for frame in frames:
            scene.frame_set(int(frame))
            depsgraph.update()
            record = convert_camera(scene, depsgraph, [])
            if record is not None:
                views[int(frame)] = record
    finally:
        scene.frame_set(current, subframe=subframe)
    return views


def convert_camera(scene, depsgraph, warnings):
    if scene.camera is None:
        return None
    cam = scene.camera.evaluated_get(depsgraph)
    width, height = render_size(scene)
    r = scene.render
    if cam.type != "CAMERA":
        warnings.append(f"Object '{cam.name}' is the scene camera but not a camera; using its view as a camera")
    elif cam.data.type == "PANO":
        warnings.append(f"Camera '{cam.name}': panoramic cameras are not supported; rendering as perspective")
    projection = cam.calc_matrix_camera(depsgraph, x=width, y=height, scale_x=r.pixel_aspect_x,
                                        scale_y=r.pixel_aspect_y)
    to_world = matrix_of(cam.matrix_world.normalized())
    ortho = cam.type == "CAMERA" and cam.data.type == "ORTHO"
    record = Camera(to_world=to_world, projection=matrix_of(projection), width=width, height=height,
                    orthographic=ortho)
    if cam.type == "CAMERA" and cam.data.dof.use_dof:
        record = replace(record, **lens(cam, to_world, ortho, warnings))
    return record


def lens(cam, to_world, ortho, warnings):
    """The depth of field fields of the core Camera for a Blender camera object whose DOF is on: the
    aperture's radius as Cycles takes it from the f-stop (the focal length in millimetres as metres over
    2 f-stop; an orthographic camera's 1 / (2 f-stop)), and the focus distance, or the focus object's (or
    its bone's) distance along the view axis."""
    dof = cam.data.dof
    fstop = max(float(dof.aperture_fstop), 1e-5)
    aperture = 1.0 / (2.0 * fstop) if ortho else float(cam.data.lens) * 1e-3 / (2.0 * fstop)
    distance = float(dof.focus_distance)
    target = dof.focus_object
    if target is not None:
        point = np.array(target.matrix_world.translation, dtype=np.float64)
        bone_name = getattr(dof, "focus_subtarget", "")
        if bone_name and target.pose is not None:
            bone = target.pose.bones.get(bone_name)
            if bone is None:
                warnings.append(f"Camera '{cam.name}': the focus bone '{bone_name}' is not in '{target.name}'; "
                                "focusing on the object")
            else:
                point = matrix_of(target.matrix_world) @ np.append(np.array(bone.head, dtype=np.float64), 1.0)
                point = point[:3]
        view = to_world[:3, 2] / max(np.linalg.norm(to_world[:3, 2]), 1e-300)
        distance = abs(float(np.dot(view, to_world[:3, 3] - point)))
    return dict(aperture=aperture, focus_distance=distance, blades=int(dof.aperture_blades),
                blade_rotation=float(dof.aperture_rotation), aperture_ratio=float(dof.aperture_ratio))
