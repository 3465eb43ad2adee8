"""Classical beamforming: closed-form precoders, the paper's initialisations, AO and a Riemannian reference."""

from .linear import mrt, rzf, water_filling, zf, zf_directions, zf_water_filling

__all__ = ["mrt", "rzf", "water_filling", "zf", "zf_directions", "zf_water_filling"]
