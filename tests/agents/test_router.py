"""The learned router (ris_thz.agents.router): equivariance in users and RISs, a feasible action, its features
against the SVD, and the gradient of the trained objective against finite differences."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from ris_thz.agents.router import (RouterConfig, RouterPolicy, _gains, as_router_config, dominant_triplet,
                                   router_sum_rate)
from ris_thz.beamforming.base import Problem
from ris_thz.beamforming.routing import LinkGains
from ris_thz.channel.network import NetworkLinks
from ris_thz.system import network_channel, sum_rate

SMALL = RouterConfig(hidden=16, layers=2, ascent_steps=2, precoder_steps=4, eval_precoder_steps=6)


def cn(gen, *shape, scale=1.0):
    return scale * torch.complex(torch.randn(*shape, generator=gen, dtype=torch.float64),
                                 torch.randn(*shape, generator=gen, dtype=torch.float64))


def random_links(R=3, K=3, M=4, N=6, B=2, seed=0) -> Problem:
    """A normalised problem on a random RIS graph (complex128): BS sees RIS 0, 1; RIS pairs (1, 0), (0, 1),
    (2, 1); every RIS sees the users except RIS 2 user 0 (a zero row)."""
    gen = torch.Generator().manual_seed(seed)
    bs = {0: cn(gen, B, N, M, scale=0.5), 1: cn(gen, B, N, M, scale=0.3)}
    ris = {(1, 0): cn(gen, B, N, N, scale=0.05), (0, 1): cn(gen, B, N, N, scale=0.05),
           (2, 1): cn(gen, B, N, N, scale=0.08)}
    users = {r: cn(gen, B, K, N, scale=0.4) for r in range(R)}
    users[2][:, 0] = 0
    sees = torch.ones(B, K, R, dtype=torch.bool)
    sees[:, 0, 2] = False
    links = NetworkLinks(bs=bs, ris=ris, users=users, user_sees=sees,
                         direct_visible=torch.ones(B, K, dtype=torch.bool),
                         user_positions=torch.zeros(B, K, 3, dtype=torch.float64), ris_elements=[N] * R,
                         max_bounces=2, centres=torch.zeros(R, 3, dtype=torch.float64),
                         normals=torch.zeros(R, 3, dtype=torch.float64))
    return Problem([], torch.zeros(B, K, N, dtype=torch.complex128), cn(gen, B, K, M, scale=0.2),
                   torch.Generator().manual_seed(0), network=links)


def permute_users(p: Problem, perm: torch.Tensor) -> Problem:
    links = p.network
    moved = dataclasses.replace(links, users={r: g[:, perm] for r, g in links.users.items()},
                                user_sees=links.user_sees[:, perm], direct_visible=links.direct_visible[:, perm],
                                user_positions=links.user_positions[:, perm])
    return Problem([], p.g[:, perm], p.w[:, perm], p.generator, network=moved)


def permute_ris(p: Problem, perm: list[int]) -> Problem:
    """New RIS i is old RIS perm[i]."""
    links = p.network
    new = {old: i for i, old in enumerate(perm)}
    moved = dataclasses.replace(
        links, bs={new[r]: t for r, t in links.bs.items()},
        ris={(new[r], new[s]): t for (r, s), t in links.ris.items()},
        users={new[r]: t for r, t in links.users.items()}, user_sees=links.user_sees[..., perm])
    return Problem([], p.g, p.w, p.generator, network=moved)


def policy(cfg=SMALL, seed=0) -> RouterPolicy:
    torch.manual_seed(seed)
    net = RouterPolicy(cfg).double()
    net.train()
    router_sum_rate(net, random_links(seed=7))  # fits the feature offset once, as the first training batch does
    net.eval()
    return net


def test_permuting_users_permutes_the_outputs():
    net, p = policy(), random_links()
    perm = torch.tensor([2, 0, 1])
    with torch.no_grad():
        phases, F, info = net(p)
        phases2, F2, info2 = net(permute_users(p, perm))
    for a, b in zip(phases, phases2):
        assert torch.allclose(a, b, atol=1e-9)  # the RIS phases do not depend on the user order
    assert torch.allclose(F[..., perm], F2, atol=1e-9)  # the precoder's columns follow the users
    assert torch.allclose(info["serve"][..., perm], info2["serve"], atol=1e-9)


def test_permuting_riss_permutes_the_phases():
    net, p = policy(), random_links()
    perm = [2, 0, 1]
    with torch.no_grad():
        phases, F, _ = net(p)
        phases2, F2, _ = net(permute_ris(p, perm))
    for i, old in enumerate(perm):
        assert torch.allclose(phases[old], phases2[i], atol=1e-9)
    assert torch.allclose(F, F2, atol=1e-9)


def test_action_is_feasible_and_the_rate_is_the_network_model():
    net, p = policy(), random_links()
    with torch.no_grad():
        rate, F, phases, _ = router_sum_rate(net, p)
    for t in phases:
        assert torch.allclose(t.abs(), torch.ones_like(t.abs()), atol=1e-12)  # |theta| = 1
    power = F.abs().square().sum((-2, -1))
    assert torch.allclose(power, torch.ones_like(power), atol=1e-10)  # tr(F F^H) = P_t (= 1 normalised)
    assert torch.allclose(rate, sum_rate(network_channel(p.network, p.w, phases), F, 1.0))


def test_runs_at_any_number_of_users_and_riss():
    net = policy()
    for R, K in ((1, 1), (3, 5), (4, 2)):
        gen = torch.Generator().manual_seed(R + 10 * K)
        B, N, M = 2, 6, 4
        links = NetworkLinks(bs={r: cn(gen, B, N, M) for r in range(R)},
                             ris={(r, s): cn(gen, B, N, N, scale=0.05) for r in range(R) for s in range(R) if r != s},
                             users={r: cn(gen, B, K, N) for r in range(R)},
                             user_sees=torch.ones(B, K, R, dtype=torch.bool),
                             direct_visible=torch.ones(B, K, dtype=torch.bool),
                             user_positions=torch.zeros(B, K, 3, dtype=torch.float64), ris_elements=[N] * R,
                             max_bounces=2, centres=torch.zeros(R, 3), normals=torch.zeros(R, 3))
        p = Problem([], torch.zeros(B, K, N, dtype=torch.complex128), cn(gen, B, K, M), gen, network=links)
        with torch.no_grad():
            rate, F, phases, _ = router_sum_rate(net, p)
        assert len(phases) == R and F.shape == (B, M, K) and torch.isfinite(rate).all()


def test_power_iteration_triplets_equal_the_svd_on_rank_one_links():
    gen = torch.Generator().manual_seed(3)
    u, v = cn(gen, 4, 9, 1), cn(gen, 4, 1, 7)
    H = 2.5 * u @ v  # rank one
    sigma, uu, vh = dominant_triplet(H)
    U, S, Vh = torch.linalg.svd(H)
    assert torch.allclose(sigma, S[:, 0], rtol=1e-12)
    assert torch.allclose((uu.conj() * U[:, :, 0]).sum(-1).abs(), torch.ones(4, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(sigma.unsqueeze(-1).unsqueeze(-1) * uu.unsqueeze(-1) * vh.unsqueeze(-2), H, atol=1e-10)


def test_router_gains_match_the_routing_solvers_gains():
    p = random_links(N=5)
    mine = _gains(p.network, 2, 3, p.w.dtype, p.w.device)
    ref = LinkGains(p.network, 2, 3, p.w.dtype, p.w.device)
    for key in ("log_bs", "log_users"):
        assert torch.allclose(getattr(mine, key), getattr(ref, key), atol=1e-9)
    finite = torch.isfinite(ref.log_ris)
    # full-rank random links: 8 power iterations get the top singular value to a fraction of a percent
    assert torch.allclose(mine.log_ris[finite], ref.log_ris[finite], atol=2e-2)
    assert torch.equal(torch.isfinite(mine.log_ris), finite)


def test_gradient_of_the_objective_matches_finite_differences():
    torch.manual_seed(1)
    net = RouterPolicy(SMALL).double()
    p = random_links(seed=4)
    net.train()
    router_sum_rate(net, p)  # fit the offset first (a buffer, then fixed)
    params = [net.log_eta, net.score_user[2].bias, net.edge_in[0].weight]
    loss = -router_sum_rate(net, p)[0].mean()
    grads = torch.autograd.grad(loss, params)
    eps = 1e-6
    for param, grad in zip(params, grads):
        flat = param.data.view(-1)
        for idx in range(min(2, flat.numel())):
            old = flat[idx].item()
            with torch.no_grad():
                flat[idx] = old + eps
                up = -router_sum_rate(net, p)[0].mean()
                flat[idx] = old - eps
                down = -router_sum_rate(net, p)[0].mean()
                flat[idx] = old
            fd = (up - down) / (2 * eps)
            assert abs(float(grad.view(-1)[idx]) - float(fd)) <= 1e-5 * max(1.0, abs(float(fd))), (param.shape, idx)


@pytest.mark.parametrize("change, key", [
    ({"hidden": 0}, "network.hidden"), ({"ascent_steps": -1}, "network.ascent_steps"),
    ({"ascent_step": 0.0}, "network.ascent_step"), ({"cophase": 1}, "network.cophase"), ({"bogus": 1}, "network")])
def test_config_errors_name_the_key(change, key):
    with pytest.raises(ValueError, match=rf"^{key}"):
        as_router_config({**dataclasses.asdict(SMALL), **change})
