"""Classical beamforming: closed-form precoders, the paper's initialisations (Methods I and II), WMMSE,
alternating optimisation and a Riemannian-gradient reference, behind one interface::

    from ris_thz.beamforming import solve, available_solvers
    bf = solve("ao", channels, power=1000.0)   # Beamformer(F, phases, sum_rate, history, ...)

Registry names: zf_no_ris, mrt, zf, zf_wf, rzf, wmmse, method1, method2, ao, rcg, random; on a RIS network
(scenario.kind=network): zf_no_ris, route_single, route, route_exhaustive (:mod:`.routing`).
"""

from . import solvers as _solvers  # noqa: F401  (registers the solvers)
from . import routing as _routing  # noqa: F401  (registers route_single, route, route_exhaustive)
from .base import Beamformer, Problem, available_solvers, register_solver, solve, solver_options
from .linear import mrt, rzf, water_filling, zf, zf_directions, zf_water_filling
from .maxmin import maxmin_precoder
from .nullspace import method1_precoder, nullspace_directions
from .wmmse import wmmse

__all__ = [
    "Beamformer",
    "Problem",
    "available_solvers",
    "maxmin_precoder",
    "method1_precoder",
    "mrt",
    "nullspace_directions",
    "register_solver",
    "rzf",
    "solve",
    "solver_options",
    "water_filling",
    "wmmse",
    "zf",
    "zf_directions",
    "zf_water_filling",
]
