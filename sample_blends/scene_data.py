"""The sample scenes' data that needs no Blender: read by make_samples.py, which builds the .blend files, and by
the core's tests, which build the same scenes without Blender (tests/scenes.py)."""

# Reflectances of the original Cornell box walls, rounded.
WHITE = (0.73, 0.73, 0.73)
RED = (0.63, 0.065, 0.05)
GREEN = (0.14, 0.45, 0.091)
COLORS = {"White": WHITE, "Red": RED, "Green": GREEN}

# The Cornell box: its walls (corners in metres, wound to face the inside; colour), and its two boxes
# (size, where the middle of the base stands, rotation about z in degrees). tests/scenes.py builds the
# same box as a core scene from these.
CORNELL_WALLS = {
    "Floor": ([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], "White"),
    "Ceiling": ([(-1, -1, 2), (-1, 1, 2), (1, 1, 2), (1, -1, 2)], "White"),
    "Back Wall": ([(-1, 1, 0), (1, 1, 0), (1, 1, 2), (-1, 1, 2)], "White"),
    "Left Wall": ([(-1, -1, 0), (-1, 1, 0), (-1, 1, 2), (-1, -1, 2)], "Red"),
    "Right Wall": ([(1, -1, 0), (1, -1, 2), (1, 1, 2), (1, 1, 0)], "Green"),
}
CORNELL_BOXES = {"Tall Box": ((0.6, 0.6, 1.2), (-0.35, 0.3, 0.0), 18.0),
                 "Short Box": ((0.6, 0.6, 0.6), (0.4, -0.35, 0.0), -17.0)}

# The window room: a closed room 4 x 5 x 2.7 m with walls 0.2 m thick, lit through one window (1.4 x 1.2 m in
# the wall at x = 2) by a low sun and a blue sky, standing on a ground 30 m across. The archviz case: the
# light arrives from far outside the part of the scene that is seen. Blocks: (size, where the middle of the
# base stands, rotation about z in degrees, material); tests/scenes.py builds the same room as a core scene.
ROOM_COLORS = {"Plaster": (0.75, 0.75, 0.72), "Oak": (0.45, 0.3, 0.18), "Ground": (0.3, 0.3, 0.28),
               "Linen": (0.6, 0.55, 0.45)}
ROOM_BLOCKS = {
    "Floor Slab": ((4.4, 5.4, 0.2), (0.0, 0.0, -0.2), 0.0, "Oak"),
    "Ceiling Slab": ((4.4, 5.4, 0.2), (0.0, 0.0, 2.7), 0.0, "Plaster"),
    "Back Wall": ((0.2, 5.4, 2.7), (-2.1, 0.0, 0.0), 0.0, "Plaster"),
    "Left Wall": ((4.0, 0.2, 2.7), (0.0, 2.6, 0.0), 0.0, "Plaster"),
    "Right Wall": ((4.0, 0.2, 2.7), (0.0, -2.6, 0.0), 0.0, "Plaster"),
    "Window Wall Left": ((0.2, 2.0, 2.7), (2.1, 1.7, 0.0), 0.0, "Plaster"),
    "Window Wall Right": ((0.2, 2.0, 2.7), (2.1, -1.7, 0.0), 0.0, "Plaster"),
    "Window Sill": ((0.2, 1.4, 0.8), (2.1, 0.0, 0.0), 0.0, "Plaster"),
    "Window Lintel": ((0.2, 1.4, 0.7), (2.1, 0.0, 2.0), 0.0, "Plaster"),
    "Sofa": ((0.9, 2.0, 0.6), (-1.5, -1.5, 0.0), 0.0, "Linen"),
    "Table": ((0.8, 0.8, 0.5), (0.2, 0.9, 0.0), 20.0, "Oak"),
}
ROOM_GROUND = (30.0, -0.2, "Ground")    # width, height, material
ROOM_SUN = dict(elevation=25.0, azimuth=110.0, strength=5.0, angle=1.0)   # degrees, W/m^2
ROOM_SKY = ((0.45, 0.6, 1.0), 0.5)      # colour, strength
ROOM_CAMERA = dict(eye=(-1.85, 2.3, 1.55), target=(0.6, -0.9, 0.55), lens=16.0)


def sun_direction(elevation, azimuth):
    """The direction a sun's light travels, for a Blender sun turned by (90 - elevation, 0, azimuth) degrees."""
    import math
    a, c = math.radians(90.0 - elevation), math.radians(azimuth)
    return (-math.sin(c) * math.sin(a), math.cos(c) * math.sin(a), -math.cos(a))
