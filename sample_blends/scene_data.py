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
