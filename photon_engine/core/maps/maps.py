"""What stage 2 reads of one pass: its photon maps, their precomputed irradiance and the search radius."""

from contextlib import ExitStack, contextmanager
from dataclasses import dataclass

from .photon_map import PhotonMap


@dataclass
class Maps:
    """What stage 2 reads: the photon maps, the precomputed irradiance, the search radius."""

    global_map: PhotonMap = None
    caustic_map: PhotonMap = None
    irradiance: object = None           # IrradianceCache over the global map
    indirect_irradiance: object = None  # the same from photons that bounced diffusely (final_gather_rays = 0)
    caustic_cells: object = None        # Occupancy of the caustic map
    volume_map: PhotonMap = None        # the global map's photons where they scattered in media
    max_radius: float = 0.0

    @contextmanager
    def tested_against(self, geometry):
        """Within the block, the precomputed irradiance tests for walls of `geometry` (see
        IrradianceCache.tested_against); maps kept for later renders then let go of it."""
        with ExitStack() as stack:
            for cache in (self.irradiance, self.indirect_irradiance):
                if cache is not None:
                    stack.enter_context(cache.tested_against(geometry))
            yield self
