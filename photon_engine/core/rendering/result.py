"""What a render hands back: its passes, its measured figures as one typed record, its warnings; and Cancelled.

The figures are grouped as the render makes them: the scene's runtime, where
photons are seen, the photon maps (photons.tracing.PhotonStats, per map), the
time of each phase of a pass (kernels.timing.PhaseTimes), and the render as a
whole. RenderStats.as_dict() names them as the Last Render panel, the command
line and the benchmarks read them (seconds_photons_embree, global_stored, ...).
"""

from dataclasses import dataclass, field

from ..kernels.timing import PhaseTimes
from ..photons.tracing import PhotonStats


class Cancelled(Exception):
    """The user stopped the render."""


@dataclass
class RenderStats:
    """A render's measured figures. Those of the passes are summed over the passes in the image."""

    # the scene's runtime
    triangles: int = 0
    lights: int = 0
    images: int = 0
    texture_bytes: int = 0
    seconds_bvh: float = 0.0          # the Embree scene, the alpha cut-outs and the lights
    # where photons are seen (None: the render did not look)
    seconds_aiming: float = None      # the lights' check photons, and their aims when photons are traced
    seconds_importance: float = None  # the camera paths that mark where the maps are read
    # the photon maps
    maps: PhotonStats = field(default_factory=PhotonStats)
    maps_source: str = None           # "traced", "memory" or "file"; with passes from several, "+"-joined
    maps_key: str = None              # the first pass's map-cache key (None without a map cache)
    # each phase of a pass: photon maps (the first pass's with the validation and builds before it), camera pass
    photons: PhaseTimes = field(default_factory=PhaseTimes)
    camera: PhaseTimes = field(default_factory=PhaseTimes)
    # the render as a whole
    seconds_total: float = 0.0
    seconds_embree: float = 0.0       # thread-seconds inside Embree (Geometry.seconds)
    threads: int = 1
    rays: int = 0                     # rays cast into Embree, photons' and the camera's
    samples_per_pixel: int = 0
    passes: int = 0
    seconds_passes: list = field(default_factory=list)
    cancelled: bool = False
    width: int = 0
    height: int = 0

    def add_pass(self, maps, photons, camera):
        """Count a pass that is in the image: its maps (pass_maps.PassMaps: their figures, where they came
        from, their key) and the PhaseTimes of its two phases."""
        sources = set(self.maps_source.split("+")) if self.maps_source else set()
        if not sources:
            self.maps_key = maps.key
        self.maps_source = "+".join(sorted(sources | {maps.source}))
        self.maps = self.maps + maps.stats
        self.photons = self.photons + photons
        self.camera = self.camera + camera

    def as_dict(self):
        """The figures by name: seconds_bvh, global_stored, seconds_photons, seconds_camera_embree, ... (a name
        of a map not traced, or of a look at where photons are seen not made, is absent)."""
        out = {"triangles": self.triangles, "lights": self.lights, "seconds_bvh": self.seconds_bvh,
               "images": self.images, "texture_bytes": self.texture_bytes}
        for name in ("seconds_aiming", "seconds_importance"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        out.update(self.maps.as_dict(), maps_source=self.maps_source, maps_key=self.maps_key,
                   **self.photons.as_dict("photons"), **self.camera.as_dict("camera"))
        out.update(seconds_total=self.seconds_total, seconds_embree=self.seconds_embree, threads=self.threads,
                   rays=self.rays, samples_per_pixel=self.samples_per_pixel, passes=self.passes,
                   seconds_passes=list(self.seconds_passes), cancelled=self.cancelled, width=self.width,
                   height=self.height)
        return out


@dataclass
class RenderResult:
    passes: dict                                        # name -> (h, w, c) float32, row 0 at the top
    stats: RenderStats = field(default_factory=RenderStats)
    warnings: list = field(default_factory=list)
    log: list = field(default_factory=list)             # what was traced and what was skipped, in words
