"""Participating media: where rays cross them, and light in them (free flights, transmittance, the phase function)."""
