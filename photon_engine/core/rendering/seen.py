"""Where a render's photons are seen: the camera paths' marks (photons.importance), made once for every pass,
and the lights' aims there (photons.aiming), learned from pilot photons when photons are first traced."""

import time
from dataclasses import dataclass

from ..photons import aiming, importance
from ..photons.tracing import can_focus


@dataclass(frozen=True)
class Seen:
    """Where the maps are read: the render's importance.Importance, the lights' aiming.Check (None when the
    global map is not traced), and the seconds each took."""

    importance: object
    checked: object
    seconds_aiming: float
    seconds_importance: float


def where_seen(scene, geometry, lights, settings):
    """The render's Seen, or None when it does not look (settings.importance off, no lights, no photons).

    Where the global map alone is traced and every light's check photons land where a first look of
    importance.FIRST_PATHS camera paths marks nearly all (a lamp in a closed room), that look is the
    importance: its global map keeps every photon, untested, and the camera paths to aim by are not needed.
    Else the full count of camera paths marks the scene."""
    if not (settings.importance and lights and (settings.global_photons > 0 or settings.caustic_photons > 0)):
        return None
    views = _views(scene)
    checked = None
    t = time.perf_counter()
    if settings.global_photons > 0:
        checked = aiming.check(scene, geometry, lights, settings)
    seconds_aiming = time.perf_counter() - t
    t = time.perf_counter()
    marks = None
    if checked is not None and not (settings.caustic_photons > 0 and can_focus(scene)):
        marks = importance.build(scene, geometry, settings, views=views, paths=importance.FIRST_PATHS)
        if not checked.everywhere(marks):
            marks = None
    if marks is None:
        marks = importance.build(scene, geometry, settings, views=views)
    return Seen(marks, checked, seconds_aiming, time.perf_counter() - t)


def _views(scene):
    """The cameras photons are placed for: every frame's (scene.views, in their order, so that each frame of
    an animation has the same: this frame's camera is among them, if perhaps a rounding apart), or the
    scene's camera alone."""
    return tuple(scene.views) or (scene.camera,)


class Aiming:
    """The lights' aims at where photons are seen (an aiming.Focus), made when first asked for: a render whose
    maps all come from the map cache traces no pilot photons. seconds: the check photons' (Seen) and the
    aims' once made."""

    def __init__(self, scene, geometry, lights, settings, seen):
        self._inputs = (scene, geometry, lights, settings, seen.importance, seen.checked)
        self.seconds = seen.seconds_aiming
        self.made = None

    def focus(self):
        """The aiming.Focus, made at the first call."""
        if self.made is None:
            t = time.perf_counter()
            self.made = aiming.focus(*self._inputs)
            self.seconds += time.perf_counter() - t
        return self.made
