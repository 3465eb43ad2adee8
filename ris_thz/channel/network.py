"""A deployed RIS network (``scenario.kind=network``): R RISs placed by a layout, a BS and K users, and a
channel between every pair of nodes that see each other.

Nodes and links (all in the horizontal plane z = 0, coordinates as in :mod:`.geometry`): the BS ULA at the origin
(boresight +x), RIS r = 0 .. R-1 (vertical UPAs of ``scenario.ris_elements`` elements, unit normal n_r), users
drawn by :func:`~.geometry.draw_user_positions` (``scenario.user_layout``: ``cell`` spreads them over the cell).
The links are those of the paper's chain generalised to a graph:

==========  ===================  ===========================================================================
link        tensor               shape
==========  ===================  ===========================================================================
BS -> r     ``bs[r]``            [B, N_r, M]      (K-factor ``rician_k_h``, like the chain's H_1)
s -> r      ``ris[(r, s)]``      [B, N_r, N_s]    (``rician_k_h``, like the chain's H_i)
r -> users  ``users[r]``         [B, K, N_r]      (``rician_k_g``, like g; rows of users r does not see are 0)
BS -> k     ``Channels.w``       [B, K, M]        (``rician_k_w``; 0 where an obstacle blocks it)
==========  ===================  ===========================================================================

Each link is the project's THz model: exact per-element geometry (:func:`~.geometry.link_geometry`), the LoS
amplitude with the element model (:func:`~.fading.link_amplitude`, eqs. modelthz2-3 and the element gains), the
carrier phase and Rician fading (:func:`~.fading.rician_fading`, eq. sys_11); the direct link gets the scenario's
``direct_blockage_db`` / ``blockage_probability`` and every path into a user ``extra_loss_db``, as in a chain.

Visibility rule (:func:`visibility`), decided on the node centres:

1. a RIS reflects on its front side only: a RIS r sees a node p iff n_r . (p - c_r) > 0 (strictly in front);
   a link with a RIS at either end needs each RIS end to see the other end (a RIS never sees itself);
2. a link whose straight segment crosses an obstacle (``scenario.network.obstacles``, wall segments
   [x1, y1, x2, y2] in m) is blocked; touching an end point is not crossing;
3. the BS and the users have no facing restriction (the BS antennas and the users have no element pattern in
   the model), so BS -> RIS and BS -> user are limited by rule 1 at the RIS end and by rule 2.

``network.links=chain`` keeps only the links of the paper's fixed chain BS -> RIS 0 -> ... -> RIS R-1 -> users
(every user served through all R hops, no visibility rule): with ``layout=chain`` the channels are those of
``kind=geometric`` with I = R, bit for bit (the same draws in the same order).

The received signal over the graph is :func:`ris_thz.system.network_channel` (every walk up to
``network.max_bounces`` reflections).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from collections.abc import Sequence
from typing import List

import torch

from .geometry import Layout, draw_user_positions, link_geometry, ris_shape, scenario_layout
from .constants import wavelength
from .fading import carrier_phase, link_amplitude, rician_fading
from .random import draw_device

Tensor = torch.Tensor
NETWORK_LAYOUTS = ("walls", "grid", "random", "list", "chain")
NETWORK_LINKS = ("visible", "chain")
MAX_BOUNCES = 4  # walks of up to 4 reflections; each further one costs ~N^2 beta^2 (~1e-5 at 5 m, N = 64)


@dataclass
class NetworkConfig:
    """The RIS deployment of ``scenario.kind=network`` (nested as ``scenario.network``). Units: m, degrees."""

    layout: str = "walls"  # walls (alternating side walls of the room) | grid | random | list | chain (the paper's chain of scenario.placement with I = R)
    num_ris: int = 4  # R, the deployed RISs (list: must equal the number of positions)
    room_length_m: float = 20.0  # the room spans x in [0, room_length_m] (BS at x = 0), m
    room_width_m: float = 8.0  # and y in [-room_width_m / 2, room_width_m / 2], m
    layout_seed: int = 0  # random only: RIS positions are fixed infrastructure, drawn from this seed
    positions: List[List[float]] = field(default_factory=list)  # list only: [[x, y], ...] RIS centres, m
    orientations_deg: List[float] = field(default_factory=list)  # list only: normal of each RIS, degrees from +x (counter-clockwise)
    obstacles: List[List[float]] = field(default_factory=list)  # wall segments [[x1, y1, x2, y2], ...] that block every link crossing them, m
    links: str = "visible"  # visible (every pair that sees each other) | chain (only BS -> RIS 0 -> ... -> RIS R-1 -> users)
    max_bounces: int = 2  # reflections per walk in the signal model (every walk BS -> ... -> user of up to this many RISs)


def network_of(cfg) -> NetworkConfig:
    """``cfg.network`` as a :class:`NetworkConfig` (a ScenarioConfig holds one already)."""
    net = getattr(cfg, "network", None)
    return net if isinstance(net, NetworkConfig) else NetworkConfig(**dict(net or {}))


def _fail(key: str, requirement: str, value) -> None:
    raise ValueError(f"network.{key}: must be {requirement}, got {value!r}")


def validate_network(cfg) -> None:
    """One-line ValueErrors naming ``network.<key>`` (or the scenario key a network does not support)."""
    net = network_of(cfg)
    if net.layout not in NETWORK_LAYOUTS:
        _fail("layout", f"one of {list(NETWORK_LAYOUTS)}", net.layout)
    if net.links not in NETWORK_LINKS:
        _fail("links", f"one of {list(NETWORK_LINKS)}", net.links)
    if isinstance(net.num_ris, bool) or not isinstance(net.num_ris, int) or not 1 <= net.num_ris <= 16:
        _fail("num_ris", "an integer in [1, 16]", net.num_ris)
    if isinstance(net.max_bounces, bool) or not isinstance(net.max_bounces, int) or not 1 <= net.max_bounces <= MAX_BOUNCES:
        _fail("max_bounces", f"an integer in [1, {MAX_BOUNCES}]", net.max_bounces)
    if net.links == "chain" and net.max_bounces < net.num_ris:
        _fail("max_bounces", f">= num_ris = {net.num_ris} with links=chain (the chain's one walk has R reflections)",
              net.max_bounces)
    for key in ("room_length_m", "room_width_m"):
        value = getattr(net, key)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            _fail(key, "a finite number > 0 (m)", value)
    if net.layout == "list":
        if len(net.positions) != net.num_ris or any(len(p) != 2 for p in net.positions):
            _fail("positions", f"num_ris = {net.num_ris} pairs [x, y] with layout=list", net.positions)
        if len(net.orientations_deg) != net.num_ris:
            _fail("orientations_deg", f"num_ris = {net.num_ris} angles with layout=list", net.orientations_deg)
    elif net.positions or net.orientations_deg:
        _fail("positions", "empty unless layout=list (and so must orientations_deg)", net.positions)
    if any(len(o) != 4 for o in net.obstacles):
        _fail("obstacles", "a list of segments [x1, y1, x2, y2]", net.obstacles)
    for key, value, allowed in (("small_scale", cfg.small_scale, "rician"), ("subcarriers", cfg.subcarriers, 1)):
        if value != allowed:
            raise ValueError(f"{key}: must be {allowed!r} with kind=network, got {value!r}")
    check_unread_by_network(cfg)


# What a network never reads (the chain's keys): R = network.num_ris RISs replace the chain's I = num_hops, and
# each user's route (0 .. max_bounces RISs) replaces the hop count.
NETWORK_UNREAD = {"num_hops": "the network has scenario.network.num_ris RISs and every user its own route of up "
                              "to scenario.network.max_bounces of them"}
# The chain's placement keys: read by layout=chain only (network_layout -> scenario_layout).
CHAIN_LAYOUT_KEYS = ("placement", "disk_diameter_m", "layout_seed", "ris_offset_m", "ends_offset_m", "ris_facing",
                     "ris_tilt_deg")


def reads_distance(cfg) -> bool:
    """Whether a network scenario reads ``distance_m`` (d): as the centre of the users' disk
    (``user_layout=cluster``) or to place the RISs of ``layout=chain``; ``cell`` users ignore it."""
    return network_of(cfg).layout == "chain" or cfg.user_layout != "cell"


def network_unread_fields(cfg) -> dict[str, str]:
    """Scenario field -> why ``kind=network`` ignores it, for this deployment (module doc)."""
    out = dict(NETWORK_UNREAD)
    if network_of(cfg).layout != "chain":
        out.update({k: "it places the RISs of network.layout=chain only" for k in CHAIN_LAYOUT_KEYS})
    if not reads_distance(cfg):
        out["distance_m"] = (f"the users are drawn over the cell, x in [cell_min_m, cell_max_m] = "
                             f"[{cfg.cell_min_m:g}, {cfg.cell_max_m:g}] m")
    return out


def check_unread_by_network(cfg) -> None:
    """A scenario key that ``kind=network`` ignores must keep its default (so no user gets numbers for a setting
    that was silently dropped); ValueError naming the first one that differs. The defaults that are always
    present (``hop`` = 2, ``distance`` = 10 m through the presets) pass unread."""
    fields = {f.name: f for f in dataclasses.fields(cfg)}  # cfg: a ScenarioConfig
    for name, why in network_unread_fields(cfg).items():
        f = fields[name]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if getattr(cfg, name) != default:
            raise ValueError(f"{name}: has no effect for kind=network ({why}); drop the override, got "
                             f"{getattr(cfg, name)!r}")


def check_network_distances(scenario, key: str, values) -> None:
    """``distances`` (evaluate) / ``distance_range`` (train) sweep d, which a network with ``cell`` users does not
    read (:func:`reads_distance`): refused there (ValueError naming ``key``); no-op for other kinds."""
    if scenario.kind != "network" or not isinstance(values, Sequence) or not values or reads_distance(scenario):
        return  # (a ScenarioConfig or the composed scenario node)
    raise ValueError(f"{key}: has no effect for scenario.kind=network with user_layout=cell (the users are drawn "
                     f"over the cell, x in [{scenario.cell_min_m:g}, {scenario.cell_max_m:g}] m); drop it, got "
                     f"{list(values)!r}")


def _unit(v: Tensor) -> Tensor:
    return v / v.norm(dim=-1, keepdim=True)


def _towards_bs_and_cell(centres: Tensor, cfg) -> Tensor:
    """Normals halving the directions to the BS and to the cell centre ((cell_min + cell_max) / 2, 0, 0);
    a RIS on that line faces the BS."""
    to_bs = _unit(-centres)
    cell = torch.tensor([0.5 * (cfg.cell_min_m + cfg.cell_max_m), 0.0, 0.0], dtype=torch.float64)
    to_cell = cell - centres
    to_cell = to_cell / to_cell.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    bisector = to_bs + to_cell
    length = bisector.norm(dim=-1, keepdim=True)
    return torch.where(length > 1e-9, bisector / length.clamp_min(1e-300), to_bs)


def network_layout(cfg) -> Layout:
    """RIS centres and normals of the deployment (float64, CPU), as a :class:`~.geometry.Layout` with I = R.

    * ``walls``: RIS j at x = L (j + 1) / (R + 1) on the side wall y = +W/2 (j even) or -W/2 (j odd), facing into
      the room (normal -y or +y);
    * ``grid``: a ceil(sqrt R) x ceil(R / ceil(sqrt R)) grid over the room, row-major, the first R points;
    * ``random``: uniform over the room from ``layout_seed``;
    * ``list``: ``positions`` and ``orientations_deg`` as given;
    * ``chain``: the paper's RISs, :func:`~.geometry.scenario_layout` with I = R (``scenario.placement``,
      ``ris_facing``, ``ris_tilt_deg``).

    ``grid`` and ``random`` RISs face the bisector of the BS and the cell centre (:func:`_towards_bs_and_cell`).
    """
    net = network_of(cfg)
    R = int(net.num_ris)
    if net.layout == "chain":
        return scenario_layout(dataclasses.replace(cfg, num_hops=R))
    L, W = float(net.room_length_m), float(net.room_width_m)
    if net.layout == "walls":
        j = torch.arange(R, dtype=torch.float64)
        side = torch.where(j % 2 == 0, 1.0, -1.0).to(torch.float64)
        centres = torch.stack([L * (j + 1) / (R + 1), side * W / 2, torch.zeros_like(j)], dim=-1)
        normals = torch.stack([torch.zeros_like(j), -side, torch.zeros_like(j)], dim=-1)
    elif net.layout == "list":
        centres = torch.tensor([[float(x), float(y), 0.0] for x, y in net.positions], dtype=torch.float64)
        a = torch.tensor([math.radians(float(o)) for o in net.orientations_deg], dtype=torch.float64)
        normals = torch.stack([a.cos(), a.sin(), torch.zeros_like(a)], dim=-1)
    else:
        if net.layout == "grid":
            nx = math.ceil(math.sqrt(R))
            ny = math.ceil(R / nx)
            ix, iy = torch.meshgrid(torch.arange(nx, dtype=torch.float64), torch.arange(ny, dtype=torch.float64),
                                    indexing="xy")
            x = (L * (ix + 1) / (nx + 1)).reshape(-1)[:R]
            y = (W * ((iy + 1) / (ny + 1) - 0.5)).reshape(-1)[:R]
        else:  # random
            u = torch.rand(R, 2, generator=torch.Generator().manual_seed(int(net.layout_seed)), dtype=torch.float64)
            x, y = L * u[:, 0], W * (u[:, 1] - 0.5)
        centres = torch.stack([x, y, torch.zeros_like(x)], dim=-1)
        normals = _towards_bs_and_cell(centres, cfg)
    lam = wavelength(cfg.frequency_hz)
    return Layout(bs_position=torch.zeros(3, dtype=torch.float64),
                  bs_axis=torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64), ris_centres=centres,
                  ris_normals=normals, ris_shapes=[ris_shape(cfg.ris_elements, cfg.ris_rows)] * R,
                  user_centre=torch.tensor([float(cfg.distance_m), 0.0, 0.0], dtype=torch.float64),
                  wavelength_m=lam, spacing_m=cfg.element_spacing_wl * lam,
                  bs_spacing_m=cfg.bs_spacing_wavelengths * lam)


# ---- visibility ---------------------------------------------------------------------------------------------
def in_front(centre: Tensor, normal: Tensor, point: Tensor) -> Tensor:
    """Whether ``point`` [..., 3] lies strictly in the front half-space of a surface at ``centre`` [3] with unit
    ``normal`` [3]: n . (p - c) > 0 (rule 1 of the module doc). Returns bool [...]."""
    return ((point - centre) * normal).sum(-1) > 0


def crosses(a: Tensor, b: Tensor, obstacles: Tensor) -> Tensor:
    """Whether the segment a -> b (x-y of [..., 3] points) properly crosses any obstacle segment ([O, 4]:
    x1, y1, x2, y2): the ends of each segment lie strictly on opposite sides of the other's line (orientation
    test; touching or collinear overlap is not a crossing). Returns bool [...] (False without obstacles)."""
    shape = torch.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    if obstacles.numel() == 0:
        return torch.zeros(shape, dtype=torch.bool, device=a.device)
    p, q = a[..., None, :2], b[..., None, :2]  # [..., 1, 2]
    o = obstacles.to(a)
    s, t = o[:, :2], o[:, 2:]  # [O, 2]

    def side(u, v, w):  # sign of cross(v - u, w - u)
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    opposite_ab = side(p, q, s) * side(p, q, t) < 0
    opposite_st = side(s, t, p) * side(s, t, q) < 0
    return (opposite_ab & opposite_st).any(-1).expand(shape)


@dataclass
class Visibility:
    """Which links exist (module doc, rules 1-3). ``bs`` [R], ``ris`` [R, R] (entry (r, s): s -> r), ``users``
    [B, K, R], ``direct`` [B, K]; all bool."""

    bs: Tensor
    ris: Tensor
    users: Tensor
    direct: Tensor


def visibility(layout: Layout, user_positions: Tensor, obstacles: Tensor, links: str = "visible") -> Visibility:
    """The links of a deployment; ``links="chain"``: only those of the fixed chain (module doc)."""
    c, n = layout.ris_centres, layout.ris_normals  # [R, 3]
    R = c.shape[0]
    bs = layout.bs_position
    users = user_positions.to(c)  # [B, K, 3]
    direct = ~crosses(bs.expand_as(users), users, obstacles)
    if links == "chain":
        eye = torch.eye(R, dtype=torch.bool)
        ris = torch.zeros(R, R, dtype=torch.bool)
        ris[1:, :-1] = eye[1:, 1:]  # s -> s + 1
        last = torch.zeros(R, dtype=torch.bool)
        last[-1] = True
        return Visibility(bs=torch.arange(R) == 0, ris=ris, users=last.expand(*users.shape[:2], R), direct=direct)
    vis_bs = in_front(c, n, bs) & ~crosses(bs.expand_as(c), c, obstacles)
    front = in_front(c[:, None], n[:, None], c[None, :])  # [r, s]: s in front of r
    ris = front & front.T & ~crosses(c[:, None].expand(R, R, 3), c[None, :].expand(R, R, 3), obstacles)
    ris &= ~torch.eye(R, dtype=torch.bool)
    u = users[..., None, :]  # [B, K, 1, 3]
    vis_users = in_front(c, n, u) & ~crosses(c.expand(*u.shape[:2], R, 3), u, obstacles)
    return Visibility(bs=vis_bs, ris=ris, users=vis_users, direct=direct)


# ---- the links of one batch ---------------------------------------------------------------------------------
@dataclass
class NetworkLinks:
    """The channels of a RIS network for one batch (module doc for the keys and shapes). Batched tensors have
    the batch first; ``centres`` / ``normals`` [R, 3] (CPU, float64) are the deployment, shared by the batch.

    Attributes:
        bs: r -> [B, N_r, M] BS -> RIS r, for the RISs the BS sees.
        ris: (r, s) -> [B, N_r, N_s] RIS s -> RIS r, for the pairs that see each other.
        users: r -> [B, K, N_r] RIS r -> users (row k zero where user k does not see RIS r).
        user_sees: [B, K, R] bool; direct_visible: [B, K] bool (False: an obstacle blocks w_k).
        user_positions: [B, K, 3] float64, m.
        ris_elements: N_r of every RIS.
        max_bounces: reflections per walk in :func:`ris_thz.system.network_channel`.
    """

    bs: dict
    ris: dict
    users: dict
    user_sees: Tensor
    direct_visible: Tensor
    user_positions: Tensor
    ris_elements: list
    max_bounces: int
    centres: Tensor
    normals: Tensor

    @property
    def num_ris(self) -> int:
        return len(self.ris_elements)

    def map(self, fn, users_fn=None) -> "NetworkLinks":
        """A copy with ``fn`` applied to every batched tensor (``users_fn``, default ``fn``, to the user links)."""
        users_fn = fn if users_fn is None else users_fn
        return dataclasses.replace(
            self, bs={r: fn(t) for r, t in self.bs.items()}, ris={k: fn(t) for k, t in self.ris.items()},
            users={r: users_fn(t) for r, t in self.users.items()}, user_sees=fn(self.user_sees),
            direct_visible=fn(self.direct_visible), user_positions=fn(self.user_positions))

    def to(self, device=None, dtype=None) -> "NetworkLinks":
        def cv(t):
            return t.to(device=device, dtype=dtype) if dtype is not None and t.is_complex() else t.to(device)
        return self.map(cv)

    def index(self, index) -> "NetworkLinks":
        return self.map(lambda t: t[index])

    def repeat(self, copies: int) -> "NetworkLinks":
        """``copies`` stacked copies of the batch (row r * B + b), as ``Problem.repeat``."""
        return self.map(lambda t: t.repeat(copies, *([1] * (t.ndim - 1))))

    def repeat_interleave(self, copies: int) -> "NetworkLinks":
        return self.map(lambda t: t.repeat_interleave(copies, 0))

    def scale_users(self, factor: Tensor) -> "NetworkLinks":
        """The user links times ``factor`` [B] (the receiver-side scaling of the normalised problem)."""
        f = factor.view(-1, 1, 1)
        return dataclasses.replace(self, users={r: t * f.to(t.dtype) for r, t in self.users.items()})

    @staticmethod
    def concat(parts) -> "NetworkLinks":
        """The batches of ``parts`` (the same deployment) one after another."""
        first = parts[0]
        cat = lambda get: torch.cat([get(p) for p in parts])  # noqa: E731
        return dataclasses.replace(
            first, bs={r: cat(lambda p: p.bs[r]) for r in first.bs},
            ris={k: cat(lambda p: p.ris[k]) for k in first.ris}, users={r: cat(lambda p: p.users[r]) for r in first.users},
            user_sees=cat(lambda p: p.user_sees), direct_visible=cat(lambda p: p.direct_visible),
            user_positions=cat(lambda p: p.user_positions))


def _rician_link(cfg, common: dict, lam: float, dtype, tx, rx: Tensor, rx_normal, k_factor: float, shape,
                 generator, device) -> Tensor:
    """One link of the network: LoS from the exact geometry and Rician fading (eq. sys_11), the chain's model."""
    tx_pos, tx_normal = tx
    geom = link_geometry(tx_pos, rx, tx_normal=tx_normal, rx_normal=rx_normal, wavefront=cfg.wavefront)
    amp = link_amplitude(geom, **common)
    phase = carrier_phase(geom.phase_distance, lam, dtype)
    return rician_fading(amp, phase, k_factor, shape, generator, device)


def sample_network_channels(cfg, batch_size: int, generator, device, dtype, *, kappa_per_m: float, noise_power: float,
                            receiver_loss):
    """``batch_size`` realisations of the network scenario ``cfg`` -> :class:`~.container.Channels` with
    ``H = []``, ``w`` [B, K, M] and ``network`` the :class:`NetworkLinks`. ``kappa_per_m``, ``noise_power`` and
    ``receiver_loss`` are the scenario's (:mod:`.scenario` hands them in: it imports this module).

    Draw order (so that ``links=chain`` with ``layout=chain`` reproduces ``kind=geometric``): for every RIS r in
    turn the BS -> r link, then every s -> r link (s ascending); the users; every r -> users link (r ascending);
    the direct links; the blockage draw."""
    from .container import Channels

    net = network_of(cfg)
    layout = network_layout(cfg)
    lam = layout.wavelength_m
    common = dict(frequency_hz=cfg.frequency_hz, kappa_per_m=kappa_per_m,
                  element_model=cfg.element_model, spacing_wl=cfg.element_spacing_wl,
                  cos_q_exponent=cfg.cos_q_exponent)
    R, B, K, M = int(net.num_ris), int(batch_size), int(cfg.users), int(cfg.antennas)
    obstacles = torch.tensor(net.obstacles, dtype=torch.float64).reshape(-1, 4)
    link = lambda tx, rx, rx_normal, k, shape: _rician_link(cfg, common, lam, dtype, tx, rx, rx_normal, k,  # noqa: E731
                                                             shape, generator, device)
    bs_node = (layout.bs_elements(M).to(device), None)
    ris_nodes = [(layout.ris_elements(r).to(device), layout.ris_normals[r].to(device)) for r in range(R)]
    # the RIS-side visibility does not depend on the users: decide it on a dummy user first
    static = visibility(layout, torch.zeros(1, 1, 3, dtype=torch.float64), obstacles, net.links)
    bs_links, ris_links = {}, {}
    for r in range(R):
        pos, normal = ris_nodes[r]
        if bool(static.bs[r]):
            bs_links[r] = link(bs_node, pos, normal, cfg.rician_k_h, (B, pos.shape[0], M))
        for s in range(R):
            if bool(static.ris[r, s]):
                ris_links[(r, s)] = link(ris_nodes[s], pos, normal, cfg.rician_k_h, (B, pos.shape[0],
                                                                                    ris_nodes[s][0].shape[0]))
    positions = draw_user_positions(cfg, layout, B, generator, device)  # [B, K, 3]
    vis = visibility(layout, positions.cpu(), obstacles, net.links)
    users = positions[:, :, None, :]
    user_links = {}
    for r in range(R):
        if bool(vis.users[..., r].any()):
            n_r = ris_nodes[r][0].shape[0]
            g = link(ris_nodes[r], users, None, cfg.rician_k_g, (B, K, 1, n_r)).squeeze(-2)
            sees = vis.users[..., r].to(device)
            user_links[r] = g if bool(sees.all()) else g.masked_fill(~sees[..., None], 0)
    w = link(bs_node, users, None, cfg.rician_k_w, (B, K, 1, M)).squeeze(-2)
    if cfg.direct_blockage_db > 0:
        w = w * 10.0 ** (-cfg.direct_blockage_db / 20.0)
    if cfg.extra_loss_db > 0:  # receiver-side loss, once on every path into a user
        user_links = {r: receiver_loss(g, cfg.extra_loss_db) for r, g in user_links.items()}
        w = receiver_loss(w, cfg.extra_loss_db)
    if cfg.blockage_probability > 0:
        rand_device = draw_device(generator, device)
        blocked = torch.rand(B, K, 1, generator=generator, device=rand_device) < cfg.blockage_probability
        w = w.masked_fill(blocked.to(device), 0)
    if not bool(vis.direct.all()):
        w = w.masked_fill(~vis.direct[..., None].to(device), 0)
    links = NetworkLinks(bs=bs_links, ris=ris_links, users=user_links, user_sees=vis.users.to(device),
                         direct_visible=vis.direct.to(device), user_positions=positions,
                         ris_elements=[ris_nodes[r][0].shape[0] for r in range(R)], max_bounces=int(net.max_bounces),
                         centres=layout.ris_centres, normals=layout.ris_normals)
    meta = {"scenario": cfg.name, "kind": "network", "wavelength_m": lam, "kappa_per_m": common["kappa_per_m"],
            "bs_position": layout.bs_position, "ris_centres": layout.ris_centres, "user_centre": layout.user_centre,
            "obstacles": obstacles}
    return Channels(H=[], g=None, w=w, noise_power=noise_power, meta=meta, network=links)


def chain_links(H, g, max_bounces: int | None = None) -> NetworkLinks:
    """The links of a fixed chain (``H`` I tensors, ``g`` [B, K, N_I]) as a network: BS -> RIS 0, RIS i -> i + 1,
    RIS I-1 -> users. :func:`ris_thz.system.network_channel` of it is :func:`ris_thz.system.cascaded_channel`."""
    I = len(H)
    B, K = g.shape[:2]
    dev = g.device
    sees = torch.zeros(B, K, I, dtype=torch.bool, device=dev)
    sees[..., -1] = True
    return NetworkLinks(bs={0: H[0]}, ris={(i + 1, i): H[i + 1] for i in range(I - 1)}, users={I - 1: g},
                        user_sees=sees, direct_visible=torch.ones(B, K, dtype=torch.bool, device=dev),
                        user_positions=torch.zeros(B, K, 3, dtype=torch.float64, device=dev),
                        ris_elements=[h.shape[1] for h in H], max_bounces=I if max_bounces is None else max_bounces,
                        centres=torch.zeros(I, 3, dtype=torch.float64), normals=torch.zeros(I, 3, dtype=torch.float64))
