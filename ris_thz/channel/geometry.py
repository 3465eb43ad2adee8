"""Scenario geometry: array element positions, RIS placement, user drops and per-element-pair link geometry.

Coordinates are 3-D in m, float64 (phases of ~1e4 rad at 0.12 THz need the precision): the BS sits at the
origin, the user cluster centre at (d, 0, 0), everything at height z = 0. The BS ULA lies along y (boresight +x),
its antennas ``bs_spacing_wavelengths`` apart (lambda/2 by default); each RIS is a vertical UPA (rows along z,
columns along the horizontal tangent of its surface) with ``element_spacing_wl`` spacing (the paper's 2 lambda).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .constants import wavelength
from .random import draw_device

Tensor = torch.Tensor
PLACEMENTS = ("chain", "random_disk", "ends")
RIS_FACINGS = ("bisector", "previous")
WAVEFRONTS = ("spherical", "planar")
USER_POSITIONS = ("per_sample", "per_batch")
USER_LAYOUTS = ("cluster", "cell")  # one disk of users around the user centre | every user on its own
_Z = (0.0, 0.0, 1.0)


def ris_shape(ris_elements: int, ris_rows: int | None = None) -> tuple[int, int]:
    """UPA (rows, cols) with rows * cols = N_i: ``ris_rows`` if given, else the most square factorisation
    (64 -> 8 x 8, 128 -> 8 x 16)."""
    if int(ris_elements) <= 0:
        raise ValueError(f"ris_elements: must be >= 1, got {ris_elements}")
    n = int(ris_elements)
    if ris_rows is None:
        rows = max(r for r in range(1, math.isqrt(n) + 1) if n % r == 0)
    else:
        rows = int(ris_rows)
        if rows <= 0 or n % rows:
            raise ValueError(f"ris_rows: {ris_rows} rows do not tile ris_elements={n} (rows * cols must equal N_i)")
    return rows, n // rows


def _unit(v: Tensor) -> Tensor:
    return v / v.norm(dim=-1, keepdim=True)


def ula_positions(num_elements: int, spacing_m: float, centre: Tensor, axis: Tensor) -> Tensor:
    """Uniform linear array centred at ``centre`` along unit vector ``axis``: [num_elements, 3]."""
    offsets = (torch.arange(num_elements, dtype=torch.float64) - (num_elements - 1) / 2) * spacing_m
    return centre + offsets[:, None] * axis


def upa_positions(rows: int, cols: int, spacing_m: float, centre: Tensor, normal: Tensor) -> Tensor:
    """Vertical uniform planar array facing ``normal`` (horizontal): [rows * cols, 3], index = row * cols + col."""
    tangent = _unit(torch.linalg.cross(torch.tensor(_Z, dtype=torch.float64), normal))
    up = torch.tensor(_Z, dtype=torch.float64)
    r = (torch.arange(rows, dtype=torch.float64) - (rows - 1) / 2) * spacing_m
    c = (torch.arange(cols, dtype=torch.float64) - (cols - 1) / 2) * spacing_m
    grid = r[:, None, None] * up + c[None, :, None] * tangent  # [rows, cols, 3]
    return centre + grid.reshape(rows * cols, 3)


@dataclass
class Layout:
    """Batch-invariant node positions of one scenario (float64, CPU). Shapes: I = num_hops."""

    bs_position: Tensor  # [3] ULA centre
    bs_axis: Tensor  # [3] ULA direction
    ris_centres: Tensor  # [I, 3]
    ris_normals: Tensor  # [I, 3] unit normals (front side)
    ris_shapes: list  # I x (rows, cols)
    user_centre: Tensor  # [3]
    wavelength_m: float
    spacing_m: float  # RIS element spacing, m
    bs_spacing_m: float | None = None  # BS antenna spacing, m (None: spacing_m, the former shared spacing)

    def bs_elements(self, antennas: int) -> Tensor:
        """[M, 3] BS antenna positions (ULA along ``bs_axis``, ``bs_spacing_m`` apart)."""
        spacing = self.spacing_m if self.bs_spacing_m is None else self.bs_spacing_m
        return ula_positions(antennas, spacing, self.bs_position, self.bs_axis)

    def ris_elements(self, index: int) -> Tensor:
        """[N_i, 3] element positions of RIS ``index`` (0-based)."""
        rows, cols = self.ris_shapes[index]
        return upa_positions(rows, cols, self.spacing_m, self.ris_centres[index], self.ris_normals[index])


def _facing(centres: Tensor, bs: Tensor, user_centre: Tensor, facing: str) -> Tensor:
    """Normals of the RIS chain BS -> RIS_1 -> ... -> RIS_I -> users."""
    nodes = torch.cat([bs[None], centres, user_centre[None]])
    to_prev = _unit(nodes[:-2] - centres)
    to_next = _unit(nodes[2:] - centres)
    if facing == "previous":  # incidence at broadside
        return to_prev
    bisector = to_prev + to_next  # specular for a flat mirror: the normal halves the turn
    length = bisector.norm(dim=-1, keepdim=True)
    # Collinear prev/next (a straight pass-through) has no bisector: fall back to the horizontal perpendicular.
    perpendicular = _unit(torch.linalg.cross(to_next, torch.tensor(_Z, dtype=torch.float64).expand_as(to_next)))
    return torch.where(length > 1e-9, bisector / length.clamp_min(1e-300), perpendicular)


def scenario_layout(cfg) -> Layout:
    """Node positions for ``cfg`` (a ScenarioConfig or a mapping of its fields).

    * ``chain``: RIS i at x = d i / (I + 1), alternating sides y = +offset, -offset, ... (a zig-zag, so that no RIS
      sees its neighbours at grazing incidence); deterministic.
    * ``random_disk``: RIS centres uniform in a disk of diameter ``disk_diameter_m`` around the BS-user midpoint,
      drawn from a generator seeded with ``layout_seed`` (fixed infrastructure: the same for every call), and
      ordered along the BS -> user axis to form the hop chain.
    * ``ends`` (where a second hop can beat one): RIS 1 at x = -o (``ends_offset_m`` behind the BS),
      RIS I at x = d + o (the same distance behind the user-cluster centre), both on the BS-user axis and
      broadside to it, facing the link (normals +x and -x, not set by ``ris_facing``). I = 1: only the RIS near
      the BS. I > 2: the middle RISs evenly spaced in x between RIS 1 and RIS I, alternately offset by
      ``ris_offset_m`` in y (as ``chain``), facing by ``ris_facing``. Distances: BS-RIS 1 = o, RIS I-user
      centre = o, RIS 1-RIS I = d + 2 o (I = 2).

    Each ``chain`` / ``random_disk`` RIS (and each middle RIS of ``ends``) faces by ``ris_facing``: ``bisector``
    (normal halves the angle between previous and next node) or ``previous`` (normal points at the previous node).
    """
    lam = wavelength(cfg.frequency_hz)
    num_hops = int(cfg.num_hops)
    bs = torch.zeros(3, dtype=torch.float64)
    user_centre = torch.tensor([float(cfg.distance_m), 0.0, 0.0], dtype=torch.float64)
    if cfg.placement == "chain":
        i = torch.arange(1, num_hops + 1, dtype=torch.float64)
        side = torch.where(i % 2 == 1, 1.0, -1.0)
        centres = torch.stack([cfg.distance_m * i / (num_hops + 1), side * cfg.ris_offset_m, 0 * i], dim=-1)
    elif cfg.placement == "random_disk":
        gen = torch.Generator().manual_seed(int(cfg.layout_seed))
        radius = 0.5 * cfg.disk_diameter_m * torch.rand(num_hops, generator=gen, dtype=torch.float64).sqrt()
        angle = 2 * math.pi * torch.rand(num_hops, generator=gen, dtype=torch.float64)
        centres = torch.stack([radius * angle.cos(), radius * angle.sin(), 0 * radius], dim=-1) + user_centre / 2
        centres = centres[torch.argsort(centres[:, 0])]
    elif cfg.placement == "ends":
        centres = ends_centres(num_hops, float(cfg.distance_m), float(cfg.ends_offset_m), float(cfg.ris_offset_m))
    else:
        raise ValueError(f"placement: unknown {cfg.placement!r}; allowed: {', '.join(PLACEMENTS)}")
    centres = centres.reshape(num_hops, 3)
    normals = _facing(centres, bs, user_centre, cfg.ris_facing) if num_hops else centres.clone()
    if cfg.placement == "ends" and num_hops:
        normals[0] = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)  # broadside, facing the BS and the link
        if num_hops >= 2:
            normals[-1] = torch.tensor([-1.0, 0.0, 0.0], dtype=torch.float64)  # facing the users and the link
    tilt = float(getattr(cfg, "ris_tilt_deg", 0.0))
    if tilt and num_hops:
        normals = tilt_normals(normals, tilt)
    shapes = [ris_shape(cfg.ris_elements, cfg.ris_rows) for _ in range(num_hops)]
    return Layout(
        bs_position=bs,
        bs_axis=torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64),
        ris_centres=centres,
        ris_normals=normals,
        ris_shapes=shapes,
        user_centre=user_centre,
        wavelength_m=lam,
        spacing_m=cfg.element_spacing_wl * lam,
        bs_spacing_m=cfg.bs_spacing_wavelengths * lam,
    )


def tilt_normals(normals: Tensor, tilt_deg: float) -> Tensor:
    """Horizontal unit normals [I, 3] rotated about the vertical z by ``tilt_deg`` (counter-clockwise seen from
    above): (n_x cos a - n_y sin a, n_x sin a + n_y cos a, n_z)."""
    a = math.radians(tilt_deg)
    c, s = math.cos(a), math.sin(a)
    x, y, z = normals.unbind(-1)
    return torch.stack([c * x - s * y, s * x + c * y, z], dim=-1)


def ends_centres(num_hops: int, distance_m: float, ends_offset_m: float, ris_offset_m: float) -> Tensor:
    """RIS centres [I, 3] of ``placement=ends`` (m): RIS 1 at (-o, 0, 0), RIS I at (d + o, 0, 0), the middle
    RISs at x = -o + (d + 2 o) (j - 1) / (I - 1) for j = 2 .. I - 1 with y = +ris_offset_m, -ris_offset_m, ...
    (o = ``ends_offset_m``, d = ``distance_m``; see :func:`scenario_layout`)."""
    if num_hops == 0:
        return torch.zeros(0, 3, dtype=torch.float64)
    o, d = ends_offset_m, distance_m
    if num_hops == 1:
        return torch.tensor([[-o, 0.0, 0.0]], dtype=torch.float64)
    j = torch.arange(num_hops, dtype=torch.float64)  # 0 .. I-1
    x = -o + (d + 2 * o) * j / (num_hops - 1)
    side = torch.where(j % 2 == 1, 1.0, -1.0).to(torch.float64)  # j = 1 (RIS 2) on +y, as chain's RIS 1
    y = torch.where((j > 0) & (j < num_hops - 1), side * ris_offset_m, torch.zeros_like(x))
    return torch.stack([x, y, torch.zeros_like(x)], dim=-1)


def draw_user_positions(
    cfg, layout: Layout, batch_size: int, generator: torch.Generator | None = None, device=None
) -> Tensor:
    """User positions in the horizontal plane z = 0.

    * ``user_layout="cluster"``: uniform in a disk of radius ``user_spread_m`` around the user centre.
    * ``user_layout="cell"``: every user independently at x ~ U[``cell_min_m``, ``cell_max_m``] (its distance
      along the BS -> user-centre axis) and y ~ U[-``user_spread_m``, ``user_spread_m``]; the users of one
      realisation then sit at different distances (path losses) instead of sharing one.

    Both use the same two uniform draws per user, so the streams stay aligned. ``user_positions="per_sample"``
    draws new positions for every realisation, ``"per_batch"`` one drop shared by the whole batch.

    Returns:
        [B, K, 3] float64 on ``device`` (drawn on the generator's device).
    """
    draws = batch_size if cfg.user_positions == "per_sample" else 1
    rand_device = draw_device(generator, device)
    u = torch.rand(draws, cfg.users, 2, generator=generator, device=rand_device, dtype=torch.float64)
    if getattr(cfg, "user_layout", "cluster") == "cell":
        x = cfg.cell_min_m + (cfg.cell_max_m - cfg.cell_min_m) * u[..., 0]
        y = cfg.user_spread_m * (2 * u[..., 1] - 1)
        positions = torch.stack([x, y, torch.zeros_like(x)], dim=-1)
        return positions.expand(batch_size, -1, -1).to(device)
    radius = cfg.user_spread_m * u[..., 0].sqrt()
    angle = 2 * math.pi * u[..., 1]
    offset = torch.stack([radius * angle.cos(), radius * angle.sin(), torch.zeros_like(radius)], dim=-1)
    positions = layout.user_centre.to(offset.device) + offset
    return positions.expand(batch_size, -1, -1).to(device)


@dataclass
class LinkGeometry:
    """Per element pair geometry of one link, all [..., R, T] (or broadcastable to it), float64.

    ``phase_distance`` sets the carrier phase, ``amplitude_distance`` the spreading/absorption loss; ``cos_tx``
    / ``cos_rx`` are cosines between each end's normal and the direction to the other end (None without a normal).
    """

    phase_distance: Tensor
    amplitude_distance: Tensor
    cos_tx: Tensor | None
    cos_rx: Tensor | None


def link_geometry(
    tx_pos: Tensor,
    rx_pos: Tensor,
    *,
    tx_normal: Tensor | None = None,
    rx_normal: Tensor | None = None,
    wavefront: str = "spherical",
) -> LinkGeometry:
    """Distances and angles between every rx element and every tx element.

    ``spherical``: exact per-pair distances (valid inside the Fraunhofer distance 2 D^2 / lambda, ~5.5 m for an
    8 x 16 RIS at 2 lambda). ``planar``: far field, centre-to-centre distance for the amplitude and
    d_0 + u . (r - r_c) - u . (t - t_c) for the phase (u the unit centre-to-centre direction).

    Args:
        tx_pos: [..., T, 3]; rx_pos: [..., R, 3] (leading dimensions broadcast).
        tx_normal, rx_normal: [..., 3] unit normals of the ends that have an element pattern (RIS), else None.
        wavefront: ``spherical`` or ``planar``.
    """
    if wavefront not in WAVEFRONTS:
        raise ValueError(f"wavefront: unknown {wavefront!r}; allowed: {', '.join(WAVEFRONTS)}")
    tx_centre = tx_pos.mean(-2, keepdim=True)
    rx_centre = rx_pos.mean(-2, keepdim=True)
    t = tx_pos - tx_centre  # offsets from the tx centre keep the expansion below well conditioned
    r = rx_pos - tx_centre
    if wavefront == "spherical":
        # |r - t|^2 = |r|^2 + |t|^2 - 2 r.t as one batched matmul instead of a [..., R, T, 3] difference tensor.
        sq = r.square().sum(-1)[..., :, None] + t.square().sum(-1)[..., None, :] - 2 * r @ t.transpose(-1, -2)
        dist = sq.clamp_min(0.0).sqrt()
        cos_tx = cos_rx = None
        if tx_normal is not None:
            n = tx_normal[..., None, :]
            cos_tx = ((r * n).sum(-1)[..., :, None] - (t * n).sum(-1)[..., None, :]) / dist
        if rx_normal is not None:
            n = rx_normal[..., None, :]
            cos_rx = ((t * n).sum(-1)[..., None, :] - (r * n).sum(-1)[..., :, None]) / dist
        return LinkGeometry(dist, dist, cos_tx, cos_rx)
    axis = rx_centre - tx_centre  # [..., 1, 3]
    d0 = axis.norm(dim=-1, keepdim=True)  # [..., 1, 1]
    u = axis / d0
    phase = d0 + ((rx_pos - rx_centre) * u).sum(-1)[..., :, None] - (t * u).sum(-1)[..., None, :]
    cos_tx = (tx_normal[..., None, :] * u).sum(-1, keepdim=True) if tx_normal is not None else None
    cos_rx = -(rx_normal[..., None, :] * u).sum(-1, keepdim=True) if rx_normal is not None else None
    return LinkGeometry(phase, d0, cos_tx, cos_rx)
