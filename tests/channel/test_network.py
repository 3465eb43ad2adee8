"""scenario.kind=network: layouts, the visibility rule, the sampled links, and the exact signal model over the RIS
graph (a brute-force sum over walks as its twin, the fixed chain bit for bit, the truncation error)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import pytest
import torch

from ris_thz.channel import ScenarioConfig, make_generator, sample_channels, validate_scenario
from ris_thz.channel.container import concat_channels
from ris_thz.channel.network import (NetworkConfig, NetworkLinks, crosses, in_front, network_layout,
                                     visibility)
from ris_thz.system import cascaded_channel, network_channel, network_truncation_error, random_phases

torch.set_num_threads(1)


def net_cfg(**network) -> ScenarioConfig:
    base = dict(layout="walls", num_ris=4, obstacles=[[10.0, -4.0, 10.0, 1.0]])
    return ScenarioConfig(kind="network", users=3, antennas=4, ris_elements=16, element_model="aperture",
                          user_layout="cell", cell_min_m=2.0, cell_max_m=20.0, user_spread_m=3.5,
                          network=NetworkConfig(**{**base, **network}))


# ---- geometry and visibility -----------------------------------------------------------------------------------
def test_walls_layout_positions_and_normals():
    lay = network_layout(net_cfg())
    x = torch.tensor([4.0, 8.0, 12.0, 16.0], dtype=torch.float64)  # L (j + 1) / (R + 1), L = 20, R = 4
    assert torch.allclose(lay.ris_centres[:, 0], x)
    assert torch.allclose(lay.ris_centres[:, 1], torch.tensor([4.0, -4.0, 4.0, -4.0], dtype=torch.float64))
    assert torch.allclose(lay.ris_normals[:, 1], torch.tensor([-1.0, 1.0, -1.0, 1.0], dtype=torch.float64))


def test_grid_random_and_list_layouts():
    lay = network_layout(net_cfg(layout="grid", num_ris=5))
    assert lay.ris_centres.shape == (5, 3)  # 3 x 2 grid, first 5 points
    assert torch.allclose(lay.ris_centres[:3, 0], torch.tensor([5.0, 10.0, 15.0], dtype=torch.float64))
    assert torch.allclose(lay.ris_normals.norm(dim=-1), torch.ones(5, dtype=torch.float64))
    a = network_layout(net_cfg(layout="random", layout_seed=3)).ris_centres
    b = network_layout(net_cfg(layout="random", layout_seed=3)).ris_centres
    c = network_layout(net_cfg(layout="random", layout_seed=4)).ris_centres
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert bool((a[:, 0] >= 0).all() and (a[:, 0] <= 20).all() and (a[:, 1].abs() <= 4).all())
    lay = network_layout(net_cfg(layout="list", num_ris=2, positions=[[3.0, 1.0], [5.0, -2.0]],
                                 orientations_deg=[90.0, 180.0]))
    assert torch.allclose(lay.ris_normals, torch.tensor([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]], dtype=torch.float64),
                          atol=1e-12)


def test_in_front_and_crossing_rules():
    c = torch.zeros(3, dtype=torch.float64)
    n = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
    pts = torch.tensor([[1.0, 2.0, 0.0], [1.0, -2.0, 0.0], [5.0, 0.0, 0.0]], dtype=torch.float64)
    assert in_front(c, n, pts).tolist() == [True, False, False]  # grazing (n . d = 0) is not in front
    wall = torch.tensor([[1.0, -1.0, 1.0, 1.0]], dtype=torch.float64)  # x = 1, y in [-1, 1]
    p = lambda x, y: torch.tensor([x, y, 0.0], dtype=torch.float64)  # noqa: E731
    assert bool(crosses(p(0, 0), p(2, 0), wall))
    assert not bool(crosses(p(0, 0), p(2, 3), wall))  # passes above the end (2, 3): crosses x = 1 at y = 1.5
    assert not bool(crosses(p(0, 0), p(1, 0), wall))  # touching the wall is not crossing it
    assert not bool(crosses(p(0, 0), p(0.5, 0), wall))
    assert not bool(crosses(p(0, 0), p(2, 0), torch.zeros(0, 4, dtype=torch.float64)))


def test_visibility_of_the_preset_room():
    cfg = net_cfg()
    lay = network_layout(cfg)
    users = torch.tensor([[[5.0, 0.0, 0.0], [15.0, -3.0, 0.0], [12.0, 4.5, 0.0]]], dtype=torch.float64)
    vis = visibility(lay, users, torch.tensor(cfg.network.obstacles, dtype=torch.float64))
    # BS -> RIS 3 at (16, -4) crosses the wall x = 10 at y = -2.5 < 1; RIS 2 at (12, 4) is seen through the doorway
    assert vis.bs.tolist() == [True, True, True, False]
    # RISs on one wall face the same way (grazing): never visible; facing walls see each other unless the wall blocks
    assert not bool(vis.ris[2, 0]) and not bool(vis.ris[3, 1])
    assert bool(vis.ris[1, 0]) and bool(vis.ris[0, 1]) and bool(vis.ris[2, 3]) and bool(vis.ris[3, 2])
    assert not bool(vis.ris[3, 0]) and not bool(vis.ris[2, 1])  # both cross x = 10 at y = 0
    assert not bool(vis.ris.diagonal().any())
    assert vis.direct[0].tolist() == [True, False, True]  # the user at (15, -3) is behind the wall
    # (12, 4.5) is behind the top-wall RISs, and its segment to RIS 1 at (8, -4) crosses the wall at y = 0.25
    assert vis.users[0, 2].tolist() == [False, False, False, True]


def test_sampled_links_follow_the_visibility():
    cfg = net_cfg()
    ch = sample_channels(cfg, 16, generator=make_generator(0))
    net = ch.network
    assert ch.H == [] and ch.num_hops == 0 and net.num_ris == 4
    lay = network_layout(cfg)
    vis = visibility(lay, net.user_positions, torch.tensor(cfg.network.obstacles, dtype=torch.float64))
    assert sorted(net.bs) == [r for r in range(4) if vis.bs[r]]
    assert sorted(net.ris) == sorted((r, s) for r in range(4) for s in range(4) if vis.ris[r, s])
    for r, G in net.users.items():
        assert G.shape == (16, 3, 16)
        assert torch.equal(G.abs().sum(-1) > 0, vis.users[..., r])
    assert not any(bool(vis.users[..., r].any()) for r in range(4) if r not in net.users)
    assert torch.equal(ch.w.abs().sum(-1) > 0, vis.direct)
    assert torch.equal(net.user_sees, vis.users)
    again = sample_channels(cfg, 16, generator=make_generator(0))
    assert torch.equal(again.w, ch.w) and all(torch.equal(again.network.ris[k], t) for k, t in net.ris.items())


def test_slicing_concat_and_to_carry_the_links():
    ch = sample_channels(net_cfg(), 6, generator=make_generator(1))
    part = ch[2:4]
    assert part.network.user_positions.shape[0] == 2
    assert torch.equal(part.network.bs[0], ch.network.bs[0][2:4])
    whole = concat_channels([ch[:3], ch[3:]])
    assert all(torch.equal(whole.network.ris[k], t) for k, t in ch.network.ris.items())
    wide = ch.to(dtype=torch.complex128)
    assert wide.network.bs[0].dtype == torch.complex128 and wide.network.user_positions.dtype == torch.float64


@pytest.mark.parametrize("change, key", [
    (dict(layout="ring"), "network.layout"), (dict(num_ris=0), "network.num_ris"),
    (dict(max_bounces=9), "network.max_bounces"), (dict(links="all"), "network.links"),
    (dict(layout="list", num_ris=2, positions=[[1.0, 2.0]], orientations_deg=[0.0, 0.0]), "network.positions"),
    (dict(obstacles=[[1.0, 2.0, 3.0]]), "network.obstacles"),
    (dict(links="chain", max_bounces=2), "network.max_bounces"),
])
def test_validation_names_the_key(change, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        validate_scenario(net_cfg(**change))


def test_network_keys_refused_outside_kind_network():
    with pytest.raises(ValueError, match="network: has no effect for kind=geometric"):
        validate_scenario(ScenarioConfig(network=NetworkConfig(num_ris=3)))
    with pytest.raises(ValueError, match="small_scale"):
        validate_scenario(dataclasses.replace(net_cfg(), small_scale="multiray"))


# ---- the signal model -------------------------------------------------------------------------------------------
def random_network(R: int, K: int, M: int, N: int, B: int, seed: int, p_link: float = 0.6,
                   max_bounces: int = 3) -> tuple[NetworkLinks, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    cn = lambda *s: torch.randn(*s, dtype=torch.complex128, generator=gen)  # noqa: E731
    coin = lambda: bool(torch.rand((), generator=gen) < p_link)  # noqa: E731
    bs = {r: cn(B, N, M) for r in range(R) if coin() or r == 0}
    ris = {(r, s): 0.3 * cn(B, N, N) for r in range(R) for s in range(R) if r != s and coin()}
    users = {r: cn(B, K, N) for r in range(R) if coin() or r == R - 1}
    links = NetworkLinks(bs=bs, ris=ris, users=users, user_sees=torch.ones(B, K, R, dtype=torch.bool),
                         direct_visible=torch.ones(B, K, dtype=torch.bool),
                         user_positions=torch.zeros(B, K, 3, dtype=torch.float64), ris_elements=[N] * R,
                         max_bounces=max_bounces, centres=torch.zeros(R, 3), normals=torch.zeros(R, 3))
    return links, cn(B, K, M)


def walk_sum(links: NetworkLinks, w, phases, bounces: int):
    """Brute force: every walk r_1 -> ... -> r_L (L <= bounces) over existing links, its matrix product summed."""
    h = w.clone()
    R = links.num_ris
    for L in range(1, bounces + 1):
        for walk in itertools.product(range(R), repeat=L):
            if walk[0] not in links.bs or walk[-1] not in links.users:
                continue
            if any((b, a) not in links.ris for a, b in zip(walk, walk[1:])):
                continue
            x = phases[walk[0]].unsqueeze(-1) * links.bs[walk[0]]  # [B, N, M]
            for a, b in zip(walk, walk[1:]):
                x = phases[b].unsqueeze(-1) * (links.ris[(b, a)] @ x)
            h = h + links.users[walk[-1]] @ x
    return h


@pytest.mark.parametrize("K, M", [(2, 4), (5, 3)])  # user-side and BS-side orders
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_network_channel_equals_the_sum_over_walks(K, M, seed):
    links, w = random_network(R=4, K=K, M=M, N=5, B=3, seed=seed)
    phases = random_phases(3, [5] * 4, generator=torch.Generator().manual_seed(9), dtype=torch.complex128)
    for bounces in (1, 2, 3):
        assert torch.allclose(network_channel(links, w, phases, bounces), walk_sum(links, w, phases, bounces),
                              rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("hops, placement", [(1, "chain"), (2, "chain"), (3, "chain"), (2, "ends")])
@pytest.mark.parametrize("K", [2, 6])  # K <= M and K > M (M = 4)
def test_fixed_chain_is_todays_chain_bit_for_bit(hops, placement, K):
    chain = ScenarioConfig(num_hops=hops, users=K, antennas=4, ris_elements=16, placement=placement,
                           extra_loss_db=3.0, blockage_probability=0.3)
    net = dataclasses.replace(chain, kind="network", num_hops=ScenarioConfig().num_hops,  # a network reads R only
                              network=NetworkConfig(layout="chain", num_ris=hops, links="chain", max_bounces=hops))
    a = sample_channels(chain, 5, generator=make_generator(7))
    b = sample_channels(net, 5, generator=make_generator(7))
    links = b.network
    assert sorted(links.bs) == [0] and sorted(links.ris) == [(i + 1, i) for i in range(hops - 1)]
    assert sorted(links.users) == [hops - 1]
    assert torch.equal(a.H[0], links.bs[0]) and torch.equal(a.g, links.users[hops - 1]) and torch.equal(a.w, b.w)
    assert all(torch.equal(a.H[i + 1], links.ris[(i + 1, i)]) for i in range(hops - 1))
    phases = random_phases(5, [16] * hops, generator=make_generator(3))
    assert torch.equal(network_channel(links, b.w, phases), cascaded_channel(a.H, a.g, a.w, phases))


def test_truncation_error_small_at_the_defaults():
    cfg = dataclasses.replace(net_cfg(), ris_elements=64)  # the preset's sizes
    ch = sample_channels(cfg, 16, generator=make_generator(0))
    links = ch.network
    phases = random_phases(16, [64] * 4, generator=make_generator(1))
    err = network_truncation_error(links, ch.w, phases)
    assert links.max_bounces == 2
    assert float(err.max()) < 1e-3, float(err.max())
    # each further bounce is smaller again
    assert float(network_truncation_error(links, ch.w, phases, 3).max()) < float(err.max())
    assert float(network_truncation_error(links, ch.w, phases, 1).max()) > float(err.max())
