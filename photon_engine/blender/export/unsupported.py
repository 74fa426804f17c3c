"""What a scene holds that Photon Map does not render, found while its depsgraph is exported: one warning per
kind (hair, curves, point clouds, motion blur, ...) naming a few of the objects, materials
or settings and counting the rest; and which outputs of a material's, world's or light's active output node
are linked (what media.py reads a volume from).
"""

from .. import compat

# Names a warning spells out before it counts the rest.
FEW = 3

# Object types Cycles renders and Photon Map does not: (what the warning calls them).
_OBJECT_TYPES = {"CURVES": "curves", "POINTCLOUD": "point_cloud"}

# The Cycles ray visibility switches of an object, as the Visibility panel names them; a light's camera
# visibility is read (lights.convert_light), a volume's scattering has nothing to act on.
_RAYS = (("visible_camera", "camera"), ("visible_diffuse", "diffuse"), ("visible_glossy", "glossy"),
         ("visible_transmission", "transmission"), ("visible_shadow", "shadow"))

# One warning per kind, in this order: what is not rendered, then what Photon Map does instead.
MESSAGES = {
    "curves": "Photon Map renders no Curves objects (hair curves); left out: {names}",
    "point_cloud": "Photon Map renders no Point Cloud objects; left out: {names}",
    "hair": "Photon Map renders no particle hair; left out: the hair of {names}",
    "motion_blur": "Motion Blur is on (Render Properties); Photon Map renders every object where it is at the "
                   "frame, without blur",
    "holdout": "Photon Map renders holdout objects as the surfaces they are: {names}",
    "shadow_catcher": "Photon Map renders shadow catchers as the surfaces they are: {names}",
    "ray_visibility": "Photon Map shows objects to every kind of ray: Ray Visibility is off for {names}",
    "light_linking": "Photon Map does not read Light Linking: every light lights and shadows every object "
                     "({names})",
    "light_shadow": "Photon Map's lights all cast shadows: Cast Shadow is off for {names}",
    "light_nodes": "Photon Map does not read a light's shader nodes (it takes the light's Color and Power): "
                   "{names}",
}


def listed(items, few=FEW):
    """"A, B, C and 2 more" of items (in the order given)."""
    items = list(items)
    return ", ".join(items[:few]) + (f" and {len(items) - few} more" if len(items) > few else "")


def named(names, few=FEW):
    """"'A', 'B', 'C' and 2 more" of names (in the order given)."""
    return listed((f"'{name}'" for name in names), few)


def linked(socket):
    """Whether a node (not a reroute, through live links) feeds `socket`."""
    todo = [socket] if socket is not None else []
    while todo:
        for link in todo.pop().links:
            if getattr(link, "is_muted", False) or not getattr(link, "is_valid", True):
                continue
            node = link.from_node
            if node.type != "REROUTE":
                return True
            todo.extend(node.inputs)
    return False


def active_output(tree):
    """The output node of a material's, world's or light's node tree that Cycles renders; None for none."""
    return tree.get_output_node("CYCLES") if tree is not None else None


def output_links(datablock):
    """{input name: whether it is linked} of the active output node of a material, world or light; {} when
    it renders without nodes."""
    tree = getattr(datablock, "node_tree", None)
    if tree is None or not compat.uses_nodes(datablock):
        return {}
    output = active_output(tree)
    if output is None:
        return {}
    return {socket.name: linked(socket) for socket in output.inputs}


class Unsupported:
    """What the exported scene leaves out or renders otherwise: {kind: {name: [details]}} (insertion order:
    the first met is named first), each kind read once per datablock."""

    def __init__(self):
        self.found = {}
        self._objects = set()

    def note(self, kind, name, detail=None):
        details = self.found.setdefault(kind, {}).setdefault(name, [])
        if detail is not None and detail not in details:
            details.append(detail)

    def scene(self, scene):
        """The scene's settings."""
        if scene.render.use_motion_blur:
            self.note("motion_blur", "Motion Blur")

    def instance(self, inst):
        """An instance of the depsgraph: its object's type, hair, visibility, and a light's settings (each
        object read once)."""
        obj = inst.object
        kind = _OBJECT_TYPES.get(obj.type)
        if kind is not None:
            self.note(kind, instance_name(inst))
            return
        # (a million particles of one object are read once, without a name made for each)
        key = (obj.type, obj.name)
        if key in self._objects:
            return
        self._objects.add(key)
        name = instance_name(inst)
        if obj.type == "LIGHT":
            self._light(obj)
        elif inst.show_particles:
            for system in _hair_systems(obj):
                self.note("hair", name, system)
        self._visibility(obj, name)

    def _visibility(self, obj, name):
        # (a light's is_shadow_catcher can read True: it means something for surfaces only)
        if obj.type != "LIGHT" and getattr(obj, "is_holdout", False):
            self.note("holdout", name)
        if obj.type != "LIGHT" and getattr(obj, "is_shadow_catcher", False):
            self.note("shadow_catcher", name)
        off = [ray for prop, ray in _RAYS if not getattr(obj, prop, True)
               and not (obj.type == "LIGHT" and prop == "visible_camera")]
        for ray in off:
            self.note("ray_visibility", name, ray)
        # (Blender 4.0 and later)
        linking = getattr(obj, "light_linking", None)
        for prop, what in (("receiver_collection", "light"), ("blocker_collection", "shadow")):
            collection = getattr(linking, prop, None)
            if collection is not None:
                self.note("light_linking", name, f"{what} linking to '{collection.name}'")

    def _light(self, obj):
        light = obj.data
        if not getattr(light, "use_shadow", True):
            self.note("light_shadow", obj.name)
        if _light_nodes_matter(light):
            self.note("light_nodes", obj.name)

    def warnings(self):
        """One warning per kind found, in MESSAGES' order."""
        out = []
        for kind, message in MESSAGES.items():
            found = self.found.get(kind)
            if not found:
                continue
            items = [f"'{name}'" + (f" ({_details(kind, details)})" if details else "")
                     for name, details in found.items()]
            out.append(message.format(names=listed(items)))
        return out


def _details(kind, details):
    if kind in ("ray_visibility", "light_linking"):
        return ", ".join(details)
    if kind == "hair":
        return "particle system " + named(details)
    return "on " + named(details)


def instance_name(inst):
    """The name an instance is known by: its object's, with the object that instances it (particles, a
    collection instance); geometry that an object's modifiers make has the object's own name."""
    name = inst.object.name
    if inst.is_instance and inst.parent is not None and inst.parent.name != name:
        return f"{name} (instance of {inst.parent.name})"
    return name


def _hair_systems(obj):
    """Names of an object's particle systems that Cycles renders as hair strands: type Hair, rendered as
    Path, their modifier on for renders (instanced objects come through the depsgraph as instances)."""
    on = {modifier.particle_system.name for modifier in getattr(obj, "modifiers", ())
          if modifier.type == "PARTICLE_SYSTEM" and modifier.show_render}
    return [system.name for system in getattr(obj, "particle_systems", ())
            if system.name in on and system.settings.type == "HAIR" and system.settings.render_type == "PATH"]


def _light_nodes_matter(light):
    """Whether a light's nodes change its light: anything but one Emission node of white at strength 1,
    its inputs unlinked, feeding the output."""
    tree = getattr(light, "node_tree", None)
    if tree is None or not compat.uses_nodes(light):
        return False
    output = active_output(tree)
    surface = output.inputs.get("Surface") if output is not None else None
    if surface is None or not linked(surface):
        return False
    links = [link for link in surface.links if not getattr(link, "is_muted", False)]
    node = links[0].from_node if links else None
    if node is None or node.type != "EMISSION" or any(linked(s) for s in node.inputs):
        return True
    color = node.inputs.get("Color")
    strength = node.inputs.get("Strength")
    white = color is None or min(color.default_value[:3]) >= 0.999 and max(color.default_value[:3]) <= 1.001
    return not (white and (strength is None or abs(float(strength.default_value) - 1.0) < 1e-6))
