"""Beam routing over a RIS network (ris_thz.beamforming.routing): the single-user optimum against brute force,
the closed-form phases, the path-separated multi-user router against the exhaustive reference."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from ris_thz.beamforming import solve
from ris_thz.beamforming.base import Problem
from ris_thz.beamforming.routing import (LinkGains, best_routes, path_gains, path_separated_assignments,
                                         route_exhaustive, route_single, simple_paths, _path_table)
from ris_thz.channel import ScenarioConfig, make_generator, sample_channels
from ris_thz.channel.network import NetworkConfig, NetworkLinks

torch.set_num_threads(1)


def links_of(bs, ris, users, R, N, B, K, max_bounces) -> NetworkLinks:
    return NetworkLinks(bs=bs, ris=ris, users=users, user_sees=torch.ones(B, K, R, dtype=torch.bool),
                        direct_visible=torch.ones(B, K, dtype=torch.bool),
                        user_positions=torch.zeros(B, K, 3, dtype=torch.float64), ris_elements=[N] * R,
                        max_bounces=max_bounces, centres=torch.zeros(R, 3), normals=torch.zeros(R, 3))


def random_graph(seed: int, R: int, K: int = 1, M: int = 3, N: int = 6, B: int = 4, max_bounces: int | None = None):
    gen = torch.Generator().manual_seed(seed)
    cn = lambda *s: torch.randn(*s, dtype=torch.complex128, generator=gen)  # noqa: E731
    coin = lambda p: bool(torch.rand((), generator=gen) < p)  # noqa: E731
    bs = {r: cn(B, N, M) for r in range(R) if coin(0.6)}
    ris = {(r, s): cn(B, N, N) * (0.1 / math.sqrt(N)) for r in range(R) for s in range(R) if r != s and coin(0.6)}
    users = {r: cn(B, K, N) for r in range(R) if coin(0.6)}
    links = links_of(bs, ris, users, R, N, B, K, R if max_bounces is None else max_bounces)
    return Problem([], torch.zeros(B, K, 0, dtype=torch.complex128), cn(B, K, M), gen, network=links)


@pytest.mark.parametrize("seed", range(12))
def test_route_single_equals_exhaustive_on_random_graphs(seed):
    R = 1 + seed % 6  # R = 1 .. 6
    problem = random_graph(seed, R, max_bounces=min(R, 4))
    single, exhaustive = route_single(problem), route_exhaustive(problem)
    a, b = single["info"]["log_route_gain"], exhaustive["info"]["log_route_gain"]
    assert torch.equal(torch.isfinite(a), torch.isfinite(b))
    assert torch.allclose(a[torch.isfinite(a)], b[torch.isfinite(b)], rtol=1e-12)
    assert torch.equal(single["info"]["routes"], exhaustive["info"]["routes"])
    for x, y in zip(single["phases"], exhaustive["phases"]):
        assert torch.allclose(x, y, atol=1e-12)


def test_dynamic_programme_is_the_best_simple_path():
    problem = random_graph(5, R=5, K=3, max_bounces=4)
    gains = LinkGains(problem.network, 4, 3, torch.complex128, "cpu")
    routes, gain = best_routes(gains)
    table = _path_table(simple_paths(5, 4), 4, "cpu")
    brute = path_gains(gains, table).max(-1).values
    assert torch.allclose(gain, brute)
    # the routes it returns are simple paths whose gain is the reported one
    for b in range(4):
        for k in range(3):
            nodes = [int(r) for r in routes[b, k] if r >= 0]
            assert len(set(nodes)) == len(nodes)
            if nodes:
                index = simple_paths(5, 4).index(tuple(nodes))
                assert float(path_gains(gains, table[index : index + 1])[b, k, 0]) == pytest.approx(float(gain[b, k]))


def rank_one_chain(sigmas, N: int = 8, M: int = 4, seed: int = 0):
    """A route BS -> 0 -> 1 -> ... -> L-1 -> user whose links are rank one with equal element amplitudes
    (far-field LoS): H_l = sigma_l u_l v_l^H, |u_n| = |v_n| = 1 / sqrt(n)."""
    gen = torch.Generator().manual_seed(seed)
    unit = lambda n: torch.polar(torch.ones(n, dtype=torch.float64), 2 * math.pi * torch.rand(n, generator=gen,  # noqa: E731
                                                                                              dtype=torch.float64)) / math.sqrt(n)
    L = len(sigmas) - 1  # RISs
    vec = [(unit(N), unit(M if l == 0 else N)) for l in range(L)]  # (u_l receive side, v_l transmit side)
    bs = {0: (sigmas[0] * torch.outer(vec[0][0], vec[0][1].conj()))[None]}
    ris = {(l, l - 1): (sigmas[l] * torch.outer(vec[l][0], vec[l][1].conj()))[None] for l in range(1, L)}
    g = unit(N)
    users = {L - 1: (sigmas[-1] * g)[None, None]}
    links = links_of(bs, ris, users, L, N, 1, 1, L)
    w = torch.zeros(1, 1, M, dtype=torch.complex128)
    return Problem([], torch.zeros(1, 1, 0, dtype=torch.complex128), w, gen, network=links), vec, g


@pytest.mark.parametrize("sigmas", [(0.5, 2.0), (0.3, 0.2, 1.5), (0.7, 0.1, 0.4, 3.0)])
def test_route_phases_are_the_closed_form_and_reach_the_product_of_gains(sigmas):
    problem, vec, g = rank_one_chain(sigmas)
    out = route_single(problem)
    L = len(sigmas) - 1
    assert out["info"]["routes"][0, 0, :L].tolist() == list(range(L)) and int(out["info"]["hops"][0, 0]) == L
    for l in range(L):
        # Mei & Zhang: theta_n = exp(-j (arg v_out,n + arg u_in,n)), up to one common phase per RIS
        v_out = g if l == L - 1 else vec[l + 1][1].conj()
        closed = torch.polar(torch.ones(8, dtype=torch.float64), -(v_out.angle() + vec[l][0].angle()))
        ratio = out["phases"][l][0] / closed
        assert torch.allclose(ratio, ratio[0].expand_as(ratio), atol=1e-10)
    h = problem.h_eff(out["phases"])
    assert float(h.abs().square().sum()) == pytest.approx(math.prod(s * s for s in sigmas), rel=1e-9)


def test_path_separated_assignments_share_no_ris():
    paths = simple_paths(3, 2)
    for a in path_separated_assignments(3, 2, 3):
        used = [r for i in a if i < len(paths) for r in paths[i]]
        assert len(used) == len(set(used))
    # 2 users, R = 2, one hop: (direct | 0 | 1) each, minus the two that share a RIS
    assert len(path_separated_assignments(2, 1, 2)) == 9 - 2


def small_network(R: int, K: int) -> ScenarioConfig:
    return ScenarioConfig(kind="network", users=K, antennas=4, ris_elements=16, element_model="aperture",
                          user_layout="cell", cell_min_m=2.0, cell_max_m=20.0, user_spread_m=3.5,
                          network=NetworkConfig(layout="walls", num_ris=R, obstacles=[[10.0, -4.0, 10.0, 1.0]]))


@pytest.mark.parametrize("R, K, speedup", [(3, 2, None), pytest.param(4, 3, 10.0, marks=pytest.mark.slow)])
def test_route_near_exhaustive_at_a_fraction_of_its_time(R, K, speedup):
    ch = sample_channels(small_network(R, K), 4, generator=make_generator(R * 10 + K))
    solve("route", ch[:1], power=10.0, seed=0)  # one-time costs (first SVD, first autograd graph)
    routed = solve("route", ch, power=10.0, seed=0)  # its defaults: the convergence rule
    reference = solve("route_exhaustive", ch, power=10.0, seed=0, refine_iters=60)  # the test's time: 60 of 100
    ratio = float(routed.sum_rate.mean() / reference.sum_rate.mean())
    speed = reference.solve_time_s / routed.solve_time_s
    print(f"R={R} K={K}: route / exhaustive = {ratio:.4f}, time ratio {speed:.1f}x "
          f"({reference.info['assignments']} assignments)")
    assert ratio >= 0.98
    assert bool((routed.sum_rate >= 0.95 * reference.sum_rate).all())
    if speedup is not None:  # with few assignments the exhaustive search is one batch: no speed-up to claim
        assert speed >= speedup
    assert routed.info["routes"].shape == (4, K, 2) and bool((routed.info["hops"] <= 2).all())
    # path separation: no RIS on two users' routes
    for b in range(4):
        used = [int(r) for r in routed.info["routes"][b].flatten() if r >= 0]
        assert len(used) == len(set(used))


def test_chain_solvers_are_refused_on_a_network_and_routing_runs_on_a_chain():
    ch = sample_channels(small_network(2, 2), 2, generator=make_generator(0))
    with pytest.raises(ValueError, match="route"):
        solve("ao", ch, power=10.0)
    chain = sample_channels(ScenarioConfig(num_hops=2, users=1, antennas=4, ris_elements=16), 3,
                            generator=make_generator(0))
    out = solve("route_single", chain, power=10.0)
    assert out.info["hops"].tolist() == [[2], [2], [2]]  # the chain's one route through both RISs
    assert bool((out.sum_rate >= solve("zf_wf", chain, power=10.0).sum_rate - 1e-6).all())


def test_fixed_chain_is_the_best_common_chain():
    ch = sample_channels(small_network(3, 2), 3, generator=make_generator(4))
    best = solve("fixed_chain", ch, power=10.0, refine_iters=20)
    per_length = [solve("fixed_chain", ch, power=10.0, refine_iters=20, hops=h) for h in (1, 2)]
    assert torch.allclose(best.sum_rate, torch.maximum(*[b.sum_rate for b in per_length]), rtol=1e-5)
    routes = best.info["routes"]
    assert torch.equal(routes, routes[:, :1].expand_as(routes))  # every user through the same chain
    with pytest.raises(ValueError, match="hops"):
        solve("fixed_chain", ch, power=10.0, hops=3)


def test_wmmse_without_ris_serves_the_direct_links_only():
    ch = sample_channels(small_network(2, 3), 6, generator=make_generator(2))
    out = solve("wmmse_no_ris", ch, power=10.0)
    assert bool(torch.isfinite(out.sum_rate).all())
    from ris_thz.system import user_rates

    rates = user_rates(ch.w, out.F, ch.noise_tensor())
    assert torch.allclose(rates.sum(-1), out.sum_rate)
    assert bool((rates[~ch.network.direct_visible] == 0).all())  # no direct link: no rate without a RIS
    assert not bool(ch.network.direct_visible.all())
    with pytest.raises(ValueError, match="wmmse_no_ris"):  # zero forcing a blocked user is singular
        solve("zf_no_ris", ch, power=10.0)
    # with every direct link present it is the WMMSE precoder of the RIS-less chain system
    chain = sample_channels(ScenarioConfig(num_hops=0, users=3, antennas=4), 4, generator=make_generator(0))
    assert torch.allclose(solve("wmmse_no_ris", chain, power=10.0).sum_rate, solve("wmmse", chain, power=10.0).sum_rate,
                          rtol=1e-3)


def test_route_stops_by_its_convergence_rule_and_refuses_bad_options():
    ch = sample_channels(small_network(3, 2), 2, generator=make_generator(1))
    fast = solve("route", ch, power=10.0, seed=0)
    assert 0 < fast.iterations < 100  # stopped by refine_tol / refine_patience, not by refine_iters
    # a rule that never fires runs every iteration and gains at most a little over the early stop
    full = solve("route", ch, power=10.0, seed=0, refine_tol=1e-12, refine_patience=100, refine_iters=40)
    assert full.iterations == 40
    assert bool((fast.sum_rate >= 0.97 * full.sum_rate).all())
    for key, bad in (("refine_tol", 0.0), ("refine_lr", -1.0), ("refine_patience", 0), ("polish_iters", -1)):
        with pytest.raises(ValueError, match=f"{key}: must be"):
            solve("route", ch, power=10.0, **{key: bad})
