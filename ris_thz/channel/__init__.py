"""THz channel physics and scenario sampling (paper Section II.A and V.A)."""

from .container import Channels
from .iid import sample_iid_channels
from .random import complex_normal, make_generator

__all__ = ["Channels", "complex_normal", "make_generator", "sample_iid_channels"]
