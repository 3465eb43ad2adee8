"""Ray-traced channels (Sionna RT, optional extra ``ris_thz[raytrace]``): :func:`trace_channel_set` traces the
per-element channels of a BS, an RIS chain and users into a channel-set file (:mod:`ris_thz.channel.io`).
``config`` needs no ray tracer; ``trace`` imports sionna-rt when it runs."""

from .config import RaytraceConfig

__all__ = ["RaytraceConfig"]
