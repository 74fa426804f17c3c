"""Interactive rendering: progressive passes of a view in a thread of their own, restarted as the view changes.

A ViewSession holds one exported scene. show(camera) asks for that view:
the thread stops the render under way at its next progress report (a batch
of rays or photons, some milliseconds) and starts the new one. The session's
map cache keeps the photon passes already traced, which depend on the scene
alone, so a view that only moves traces no photons for the passes it has;
an edit of the scene makes a new session. image() is the mean of the passes
of the current view so far. Nothing here knows Blender: the engine's
view_update and view_draw drive it.
"""

import threading
import time
from dataclasses import replace

import numpy as np

from ..maps.map_cache import MapCache
from .driver import render
from .result import Cancelled
from .progressive import MAX_PASSES


def view_settings(settings, passes=MAX_PASSES):
    """The settings of the view's passes: the render's, with each pass small (one sample per pixel, at most
    50,000 photons a map and one gather ray), so that the first image comes within about a second, and as
    many passes as the view stays (at most `passes`). Photons cover the whole scene (no importance): they
    then do not depend on the view, and a view that moves traces none again."""
    return replace(settings, passes=passes, time_limit=0.0, samples=1, importance=False,
                   global_photons=min(settings.global_photons, 50_000),
                   caustic_photons=min(settings.caustic_photons, 50_000),
                   final_gather_rays=min(settings.final_gather_rays, 1))


class ViewSession:
    """Progressive renders of views of one scene, one at a time, in a thread.

    on_image() is called (from the thread) whenever a new image is ready. alive() (from the thread, about
    once a second while it waits) says whether whoever shows the images is still there; when it returns
    False or raises, the session closes itself, as it does when on_image raises.
    """

    def __init__(self, scene, settings, on_image=None, alive=None, passes=MAX_PASSES):
        self.scene, self.settings = scene, view_settings(settings, passes)
        self.on_image = on_image or (lambda: None)
        self.alive = alive or (lambda: True)
        self.cache = MapCache()
        self._lock = threading.Condition()
        self._wanted = None          # (generation, camera) asked for
        self._generation = 0
        self._image = None           # (generation, passes dict, passes done, seconds)
        self._closed = False
        self.error = None
        self._thread = threading.Thread(target=self._run, name="photon-map-viewport", daemon=True)
        self._thread.start()

    def show(self, camera):
        """Render the scene from `camera` (a core Camera) from now on, unless it is the one shown."""
        with self._lock:
            if self._wanted is not None and _same_camera(self._wanted[1], camera):
                return
            self._generation += 1
            self._wanted = (self._generation, camera)
            self._lock.notify_all()

    def image(self):
        """(passes, passes done, seconds) of the view last asked for, or None before its first pass."""
        with self._lock:
            if self._image is None or self._image[0] != self._generation:
                return None
            return self._image[1:]

    def close(self, wait=False):
        with self._lock:
            self._closed = True
            self._lock.notify_all()
        if wait:
            self._thread.join()

    def _still_shown(self):
        try:
            return bool(self.alive())
        except Exception:
            return False

    def _stale(self, generation):
        return self._closed or generation != self._generation

    def _run(self):
        done = -1
        while True:
            with self._lock:
                while not self._closed and (self._wanted is None or self._wanted[0] == done):
                    self._lock.wait(1.0)
                    if not self._closed and not self._still_shown():
                        self._closed = True
                if self._closed:
                    return
                generation, camera = self._wanted
                self.error = None
            done = generation
            started = time.perf_counter()

            def keep(passes, count, seconds, generation=generation):
                with self._lock:
                    if self._stale(generation):
                        return False
                    self._image = (generation, passes, count, time.perf_counter() - started)
                try:
                    self.on_image()
                except Exception:        # whoever showed the images is gone
                    self.close()
                    return False
                return True

            try:
                out = render(replace(self.scene, camera=camera), self.settings,
                             lambda fraction, message, generation=generation: not self._stale(generation),
                             map_cache=self.cache, on_pass=keep)
            except Cancelled:
                continue
            except Exception as error:   # shown by the engine; the thread waits for the next view
                self.error = f"{type(error).__name__}: {error}"
                try:
                    self.on_image()
                except Exception:
                    self.close()
                continue
            keep(out.passes, out.stats.passes, out.stats.seconds_total)


def _same_camera(a, b):
    return (a.width, a.height, a.orthographic) == (b.width, b.height, b.orthographic) and \
        np.array_equal(a.to_world, b.to_world) and np.array_equal(a.projection, b.projection)
