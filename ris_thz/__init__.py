"""ris_thz: DRL-based hybrid beamforming for multi-hop RIS-assisted THz networks."""

__version__ = "0.1.0"
