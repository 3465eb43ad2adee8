"""Schema of ``scenario.raytrace`` (``scenario.kind=raytraced``): the Sionna RT scene, where the BS, the RISs and
the users stand in it, and the tracer's options. Importing it needs no ray tracer."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class RaytraceConfig:
    """A ray-traced channel set: every BS antenna, RIS element and user is a point antenna of the scene; the
    BS ULA and the RIS UPAs are the scenario layout's (``scenario.placement``, ``distance_m``, ``ris_offset_m``,
    ``ris_facing``, ``element_spacing_wl``, ...), shifted by ``origin_m`` into the scene; users drop as the
    scenario's user layout draws them (``user_layout``, ``user_spread_m``) from ``drop_seed``, or stand at
    ``user_positions_m``; ``ris_centres_m`` replaces the placement's RIS centres (e.g. panels on a wall at a
    corner). ``scenario.element_model`` (``isotropic`` | ``aperture`` | ``cos_q``) weights every traced path by the
    element gains of its departure / arrival direction. Units: m, Hz."""

    scene: str = "simple_street_canyon"  # a built-in Sionna RT scene (sionna.rt.scene.<name>), free_space (no objects), or a Mitsuba XML scene file
    origin_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.5])  # scene coordinates of the layout's origin (the BS), m
    ris_centres_m: Optional[list[list[float]]] = None  # I x [x, y, z] layout coordinates of the RIS centres, m (facing by scenario.ris_facing towards the users' mean position); None: scenario.placement
    user_positions_m: Optional[list[list[float]]] = None  # P x [x, y, z] layout coordinates, m; realisation b serves rows b K .. b K + K - 1 (P a multiple of K); None: drops
    drops: int = 16  # realisations B drawn by the scenario's user layout (B K traced user positions); user_positions_m unset
    drop_seed: int = 0  # seed of those drops
    max_depth: int = 2  # interactions per path (0 = line of sight only)
    samples_per_src: int = 20000  # rays shot per transmitting point (Sionna's PathSolver); 2e5 found the same paths in the street canyon at 14x the time
    los: bool = True
    specular_reflection: bool = True
    diffuse_reflection: bool = False
    refraction: bool = False  # through walls (thin slabs): off, THz barely penetrates them
    materials: str = "itu"  # itu: the scene's ITU-R P.2040-4 materials as Sionna evaluates them (refused outside a material's specified range) | itu_clamped: such a material evaluated at the nearest edge of its range (an extrapolation)
    seed: int = 42  # the tracer's own sampling seed
