"""Classical beamformers: closed forms, paper Methods I/II, WMMSE, AO and RCG."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ris_thz.beamforming import (
    available_solvers,
    maxmin_precoder,
    nullspace_directions,
    solve,
    solver_options,
    water_filling,
    wmmse,
    zf,
    zf_directions,
)
from ris_thz.beamforming.ao import _blocks
from ris_thz.beamforming.base import initial_phases, normalise
from ris_thz.beamforming.phases import element_sweep, hop_factors, mm_step, quadratic_value, wmmse_phase_quadratic
from ris_thz.beamforming.linear import closed_form_precoder
from ris_thz.channel import Channels, make_generator, sample_iid_channels
from ris_thz.system import cascaded_channel, project_unit_modulus, sinr, sum_rate

C128 = torch.complex128
FAST = {"ao": {"max_iters": 30, "restarts": 2, "screen": 2}, "rcg": {"max_iters": 30, "restarts": 2}}


def iid(B=16, M=4, K=3, N=(4,), seed=0, dtype=torch.complex64, noise=1.0):
    return sample_iid_channels(B, antennas=M, users=K, ris_elements=list(N), generator=make_generator(seed),
                               dtype=dtype, noise_power=noise)


def power_of(F):
    return F.abs().square().sum(dim=(-2, -1))


# ---- closed forms ----------------------------------------------------------------------------------
def test_zf_no_interference_full_power():
    ch = iid(B=32, M=6, K=4, N=(8,))
    bf = solve("zf", ch, power=10.0)
    h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases)
    gains = (h @ bf.F).abs().square()
    signal = torch.diagonal(gains, dim1=-2, dim2=-1)
    interference = gains.sum(-1) - signal
    assert (interference <= 1e-6 * signal).all()
    torch.testing.assert_close(power_of(bf.F), torch.full((32,), 10.0), rtol=1e-5, atol=0)
    assert all(torch.allclose(t, torch.ones_like(t)) for t in bf.phases)  # phase_init="ones"


def test_method1_equals_pinv_zf_directions():
    ch = iid(B=16, M=6, K=4, N=(5,), dtype=C128)
    h = cascaded_channel(ch.H, ch.g, ch.w, initial_phases(normalise(ch, 1.0, None, make_generator(0))[0]))
    U = nullspace_directions(h)
    Z = zf_directions(h)
    cos = (U.conj() * Z).sum(-2).abs() / (U.norm(dim=-2) * Z.norm(dim=-2))
    torch.testing.assert_close(cos, torch.ones_like(cos), atol=1e-10, rtol=0)
    off = (h @ U) - torch.diag_embed(torch.diagonal(h @ U, dim1=-2, dim2=-1))
    assert off.abs().max() < 1e-10
    # water-filling Method I is exactly ZF water-filling; equal allocation is P/K per stream
    for pa in ("water_filling", "equal"):
        bf = solve("method1", ch, power=5.0, power_allocation=pa)
        torch.testing.assert_close(power_of(bf.F), torch.full((16,), 5.0, dtype=torch.float64))
    torch.testing.assert_close(solve("method1", ch, power=5.0).sum_rate, solve("zf_wf", ch, power=5.0).sum_rate)


def test_single_user_mrt_is_optimal():
    ch = iid(B=8, M=4, K=1, N=(6,), dtype=C128, noise=0.5)
    P = 3.0
    bf = solve("mrt", ch, power=P, phase_init="random")
    h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases)
    closed = torch.log2(1 + P * h.abs().square().sum((-2, -1)) / 0.5)
    torch.testing.assert_close(bf.sum_rate, closed)
    gen = make_generator(1)
    F_rand = torch.randn(8, 500, 4, 1, 2, generator=gen, dtype=torch.float64)
    F_rand = torch.view_as_complex(F_rand)
    F_rand = F_rand * (P / power_of(F_rand)).sqrt()[..., None, None]
    r_rand = sum_rate(h.unsqueeze(1).expand(-1, 500, -1, -1), F_rand, 0.5)
    assert (r_rand <= bf.sum_rate.unsqueeze(-1) + 1e-9).all()


def test_water_filling_matches_grid_k2():
    gen = make_generator(3)
    gains = torch.rand(20, 2, generator=gen, dtype=torch.float64) * 10 + 0.01
    P = torch.rand(20, generator=gen, dtype=torch.float64) * 2
    p = water_filling(gains, P)
    torch.testing.assert_close(p.sum(-1), P)
    assert (p >= 0).all()
    grid = torch.linspace(0, 1, 20001, dtype=torch.float64)
    p1 = grid.unsqueeze(0) * P.unsqueeze(-1)
    obj = torch.log2(1 + gains[:, :1] * p1) + torch.log2(1 + gains[:, 1:] * (P.unsqueeze(-1) - p1))
    best = obj.max(-1).values
    mine = torch.log2(1 + gains * p).sum(-1)
    assert (mine >= best - 1e-9).all() and (mine - best).abs().max() < 1e-6


def test_zf_no_ris_uses_direct_channel():
    ch = iid(B=8, M=4, K=3, N=(6,))
    bf = solve("zf_no_ris", ch, power=100.0)
    torch.testing.assert_close(bf.F, zf(ch.w, 100.0))
    torch.testing.assert_close(bf.sum_rate, sum_rate(ch.w, bf.F, 1.0))
    assert all(torch.equal(t, torch.ones_like(t)) for t in bf.phases)


# ---- Method II: max-min SINR -----------------------------------------------------------------------
def _bisection_maxmin(h, P, noise, iters=36, yates_iters=200):
    """Brute-force twin of Method II: bisection on the common SINR target gamma.

    Feasibility of gamma: the unnormalised uplink Yates iteration q_k <- gamma / (a_k^H S_{-k}^{-1} a_k),
    S_{-k} = noise I + sum_{j != k} q_j a_j a_j^H (explicit per-user matrices), started at q = 0, increases
    monotonically to the minimum-power point, so sum q > P proves infeasibility; otherwise its MMSE directions
    are tested in the downlink system (diag(G)/gamma - offdiag(G)) p = noise 1: p >= 0 with sum p <= P proves
    feasibility (uplink-downlink duality: equal minimum total power)."""
    K, M = h.shape
    a = h.conj()  # row k is a_k^T: h_k^T f = a_k^H f
    eye = torch.eye(M, dtype=h.dtype)
    outer = a.unsqueeze(-1) * a.conj().unsqueeze(-2)  # [K, M, M] a_k a_k^H

    def feasible(gamma):
        q = torch.zeros(K, dtype=torch.float64)
        for _ in range(yates_iters):
            S_all = noise * eye + (q.view(K, 1, 1) * outer).sum(0)
            S_minus = S_all - q.view(K, 1, 1) * outer
            x = (a.conj().unsqueeze(-2) @ torch.linalg.solve(S_minus, a.unsqueeze(-1))).real.view(K)
            q = gamma / x
            if float(q.sum()) > P:
                return False
        V = torch.linalg.solve(noise * eye + (q.view(K, 1, 1) * outer).sum(0), a.T)
        V = V / V.norm(dim=0, keepdim=True)
        G = (h @ V).abs().square()
        D = torch.diagonal(G)
        p = torch.linalg.solve(torch.diag(D / gamma) - (G - torch.diag(D)), noise * torch.ones(K, dtype=torch.float64))
        return bool((p >= 0).all()) and float(p.sum()) <= P

    lo, hi = 0.0, P * float(h.abs().square().sum(-1).max()) / noise
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


@pytest.mark.parametrize("K,M", [(3, 4), (5, 3)])
def test_method2_balanced_and_matches_bisection(K, M):
    ch = iid(B=3, M=M, K=K, N=(4,), seed=K, dtype=C128, noise=0.2)
    P = 2.0
    bf = solve("method2", ch, power=P, phase_init="random")
    h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases)
    s = sinr(h, bf.F, 0.2)
    assert ((s.max(-1).values / s.min(-1).values) - 1 < 1e-3).all()
    torch.testing.assert_close(power_of(bf.F), torch.full((3,), P, dtype=torch.float64))
    torch.testing.assert_close(bf.info["min_sinr"], s.min(-1).values, rtol=1e-6, atol=0)
    for b in range(2):
        gamma = _bisection_maxmin(h[b], P, 0.2)
        assert abs(float(s[b].min()) / gamma - 1) < 1e-3


def test_method2_complex64_balanced():
    ch = iid(B=64, M=4, K=4, N=(4,))
    bf = solve("method2", ch, power=1000.0)
    h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases)
    s = sinr(h, bf.F, 1.0)
    assert ((s.max(-1).values / s.min(-1).values) - 1 < 1e-3).all()
    # max-min beats ZF on the worst user
    s_zf = sinr(h, solve("zf", ch, power=1000.0).F, 1.0)
    assert (s.min(-1).values >= s_zf.min(-1).values * (1 - 1e-4)).all()


# ---- WMMSE ------------------------------------------------------------------------------------------
def test_wmmse_monotone_and_beats_init():
    ch = iid(B=32, M=4, K=4, N=(4,), dtype=C128)
    h = cascaded_channel(ch.H, ch.g, ch.w, initial_phases(normalise(ch, 1.0, None, make_generator(0))[0], None))
    F, hist = wmmse(h, 100.0, 1.0, max_iters=150, tol=0)
    assert hist.shape[0] == 151
    assert (hist[1:] - hist[:-1]).min() > -1e-9
    assert (hist[-1] - hist[0]).mean() > 0.1  # it does improve on ZF water-filling
    torch.testing.assert_close(power_of(F), torch.full((32,), 100.0, dtype=torch.float64))
    bf = solve("wmmse", ch, power=100.0)
    assert (bf.sum_rate >= solve("zf_wf", ch, power=100.0).sum_rate - 1e-9).all()
    # K > M works too (RZF start)
    assert solve("wmmse", iid(B=4, M=3, K=5), power=100.0).sum_rate.isfinite().all()


# ---- phase blocks -----------------------------------------------------------------------------------
def test_phase_quadratic_is_wmmse_objective_and_steps_descend():
    ch = iid(B=16, M=4, K=3, N=(5, 6), dtype=C128)
    prob, _ = normalise(ch, 1000.0, None, make_generator(0))
    th = initial_phases(prob, None, "random")
    h = prob.h_eff(th)
    F = closed_form_precoder(h, 1.0, 1.0)
    u, om, rate = _blocks(h, F)

    def wmmse_obj(theta):
        T = prob.h_eff(theta) @ F
        tot = T.abs().square().sum(-1) + 1.0
        e = u.abs().square() * tot - 2 * (u.conj() * torch.diagonal(T, dim1=-2, dim2=-1)).real + 1
        return (om * e).sum(-1)

    for i in range(2):
        R, L = hop_factors(prob.H, prob.g, th, i)
        torch.testing.assert_close((L * th[i].unsqueeze(-2)) @ R + prob.w, h)  # hop-by-hop linearity
        A, b = wmmse_phase_quadratic(R, L, prob.w, F, u, om)
        other = project_unit_modulus(torch.randn(16, th[i].shape[1], dtype=C128, generator=make_generator(i)))
        c1 = wmmse_obj(th) - quadratic_value(th[i], A, b)
        c2 = wmmse_obj(th[:i] + [other] + th[i + 1:]) - quadratic_value(other, A, b)
        torch.testing.assert_close(c1, c2, rtol=1e-9, atol=1e-7)
        for new in (element_sweep(th[i], A, b), mm_step(th[i], A, b)):
            assert (quadratic_value(new, A, b) <= quadratic_value(th[i], A, b) + 1e-9).all()
            r_new = _blocks(prob.h_eff(th[:i] + [new] + th[i + 1:]), F)[2]
            assert (r_new >= rate - 1e-9).all()


# ---- AO and RCG -------------------------------------------------------------------------------------
def _rank_one(B, M, Ns, betas, seed=0):
    gen = make_generator(seed)

    def um(n):
        return torch.polar(torch.ones(B, n, dtype=torch.float64),
                           2 * math.pi * torch.rand(B, n, generator=gen, dtype=torch.float64))

    H, prev = [], M
    for n, beta in zip(Ns, betas[:-1]):
        H.append(beta * um(n).unsqueeze(-1) * um(prev).conj().unsqueeze(-2))
        prev = n
    g = betas[-1] * um(prev).unsqueeze(1)
    w = torch.zeros(B, 1, M, dtype=C128)
    return Channels(H=H, g=g, w=w, noise_power=1e-9)


@pytest.mark.parametrize("Ns,betas", [((8,), (1e-3, 2e-2)), ((6, 5), (1e-3, 3e-2, 2e-2))])
def test_ao_reaches_rank_one_optimum(Ns, betas):
    B, M, P = 6, 4, 0.5
    ch = _rank_one(B, M, Ns, betas)
    bf = solve("ao", ch, power=P, restarts=1, screen=1, max_iters=200, seed=1)
    bound = M * math.prod(n * n for n in Ns) * math.prod(b * b for b in betas)
    gain = (2.0 ** bf.sum_rate - 1) * 1e-9 / P
    assert (gain >= 0.99 * bound).all() and (gain <= bound * (1 + 1e-9)).all()
    assert ((2.0 ** bf.history[0] - 1) * 1e-9 / P < 0.5 * bound).all()  # random start is far from it


@pytest.mark.parametrize("solver", ["ao", "rcg"])
def test_ao_rcg_never_below_initial_point(solver):
    ch = iid(B=16, M=4, K=4, N=(4, 4), seed=5, dtype=C128)
    start = initial_phases(normalise(ch, 1.0, None, make_generator(0))[0], None, "random")
    init = solve("zf_wf", ch, power=1000.0, phases=start).sum_rate
    bf = solve(solver, ch, power=1000.0, phases=start, restarts=1, max_iters=60)
    torch.testing.assert_close(bf.history[0], init)
    assert (bf.sum_rate >= init - 1e-9).all()
    assert (bf.sum_rate - init).mean() > 0.5
    assert (bf.history[1:] - bf.history[:-1]).min() > -1e-9  # monotone
    torch.testing.assert_close(bf.sum_rate, bf.history[-1], rtol=1e-9, atol=1e-9)


def test_rcg_joint_and_ao_handle_k_greater_than_m():
    ch = iid(B=4, M=3, K=5, N=(6,), seed=2)
    base = solve("rzf", ch, power=100.0, phase_init="random").sum_rate
    for name, opts in (("rcg", {"max_iters": 40}), ("ao", {"max_iters": 40})):
        bf = solve(name, ch, power=100.0, restarts=2, **opts)
        assert bf.sum_rate.isfinite().all() and bf.sum_rate.mean() > base.mean()
    assert solve("rcg", ch, power=100.0, max_iters=5, restarts=1).info["precoder"] == "joint"


def test_restarts_are_deterministic_and_seeded():
    ch = iid(B=4, M=4, K=3, N=(4,))
    a = solve("rcg", ch, power=100.0, seed=3, max_iters=20)
    b = solve("rcg", ch, power=100.0, seed=3, max_iters=20)
    c = solve("rcg", ch, power=100.0, seed=4, max_iters=20)
    assert torch.equal(a.phases[0], b.phases[0]) and torch.equal(a.F, b.F)
    assert not torch.equal(a.phases[0], c.phases[0])
    r1 = solve("random", ch, power=100.0, generator=make_generator(9))
    r2 = solve("random", ch, power=100.0, generator=make_generator(9))
    assert torch.equal(r1.phases[0], r2.phases[0])


# ---- contract of every solver -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ao", "method1", "method2", "mrt", "random", "rcg", "rzf", "wmmse", "zf",
                                  "zf_no_ris", "zf_wf"])
def test_every_solver_unit_modulus_full_power(name):
    assert name in available_solvers()
    ch = iid(B=5, M=4, K=3, N=(4, 3), noise=2.0)
    bf = solve(name, ch, power=7.0, **FAST.get(name, {}))
    assert bf.F.shape == (5, 4, 3) and bf.name == name
    torch.testing.assert_close(power_of(bf.F), torch.full((5,), 7.0), rtol=1e-5, atol=0)
    assert [t.shape for t in bf.phases] == [(5, 4), (5, 3)]
    for t in bf.phases:
        torch.testing.assert_close(t.abs(), torch.ones(t.shape), rtol=1e-6, atol=1e-6)
    assert bf.sum_rate.shape == (5,) and bf.sum_rate.isfinite().all()
    assert bf.history.ndim == 2 and bf.history.shape[1] == 5 and bf.solve_time_s > 0


def test_every_solver_handles_no_ris():
    w = iid(B=3, M=4, K=3, N=()).w
    ch = Channels(H=[], g=None, w=w, noise_power=1.0)
    zf_rate = solve("zf", ch, power=10.0).sum_rate
    for name in available_solvers():
        bf = solve(name, ch, power=10.0, **FAST.get(name, {}))
        assert bf.phases == [] and bf.sum_rate.isfinite().all()
        if name in ("ao", "rcg", "wmmse"):
            assert (bf.sum_rate >= zf_rate - 1e-4).all()


def test_scale_invariance_thz_magnitudes():
    """Path gains ~1e-6 and sigma^2 ~1e-11 W (THz) give the same rates as the rescaled unit problem."""
    ch = iid(B=8, M=4, K=3, N=(4,), seed=7)
    tiny = Channels(H=[h * 1e-4 for h in ch.H], g=ch.g * 1e-3, w=ch.w * 1e-7, noise_power=1e-11)
    # cascaded and direct gains both scale by 1e-7, so the same SNR needs noise 1e-11 / 1e-14 on the original
    ref = Channels(H=ch.H, g=ch.g, w=ch.w, noise_power=1e-11 / 1e-14)
    for name in ("zf_wf", "method2", "wmmse"):
        torch.testing.assert_close(solve(name, tiny, power=0.1).sum_rate, solve(name, ref, power=0.1).sum_rate,
                                   rtol=1e-4, atol=1e-4)


# ---- bad inputs -------------------------------------------------------------------------------------
def test_bad_inputs_raise_named_value_errors():
    ch = iid(B=4, M=4, K=3, N=(4,))
    with pytest.raises(ValueError, match="unknown beamforming solver.*ao.*zf_wf"):
        solve("nope", ch, power=1.0)
    with pytest.raises(ValueError, match="power"):
        solve("zf", ch, power=0.0)
    with pytest.raises(ValueError, match="power"):
        solve("zf", ch, power=torch.ones(3))
    with pytest.raises(ValueError, match="noise_power"):
        solve("zf", ch, power=1.0, noise_power=-1.0)
    with pytest.raises(ValueError, match="phases"):
        solve("zf", ch, power=1.0, phases=[torch.ones(4, 5, dtype=torch.complex64)])
    with pytest.raises(ValueError, match="phases"):
        solve("zf", ch, power=1.0, phases=[])
    with pytest.raises(ValueError, match="phase_init"):
        solve("wmmse", ch, power=1.0, phase_init="zeros")
    with pytest.raises(ValueError, match="options.*tolerance"):
        solve("ao", ch, power=1.0, tolerance=1e-3)
    with pytest.raises(ValueError, match="restarts"):
        solve("rcg", ch, power=1.0, restarts=0)
    with pytest.raises(ValueError, match="channels"):
        solve("zf", "not channels", power=1.0)
    wide = iid(B=2, M=3, K=5, N=(4,))
    for name in ("zf", "zf_wf", "method1", "zf_no_ris"):
        with pytest.raises(ValueError, match="users.*(rzf|wmmse)"):
            solve(name, wide, power=1.0)
    with pytest.raises(ValueError, match="users"):
        solve("rcg", wide, power=1.0, precoder="zf_wf")
    assert "max_iters" in solver_options("ao") and "restarts" in solver_options("rcg")


def test_maxmin_function_api_any_power_scale():
    ch = iid(B=4, M=4, K=2, N=(3,), dtype=C128)
    h = cascaded_channel(ch.H, ch.g, ch.w, initial_phases(normalise(ch, 1.0, None, make_generator(0))[0]))
    F, gamma, _ = maxmin_precoder(h, 4.0, 0.5)
    torch.testing.assert_close(power_of(F), torch.full((4,), 4.0, dtype=torch.float64))
    torch.testing.assert_close(sinr(h, F, 0.5).min(-1).values, gamma)


# ---- hand-derived and typed references ----------------------------------------------------------------
def test_water_filling_hand_derived_levels():
    """p_k = max(0, mu - 1 / a_k), sum p_k = P, worked by hand: a = (1, 4), P = 1: mu = (1 + 1 + 1/4) / 2 = 9/8,
    p = (1/8, 7/8); a = (10, 1, 0.1), P = 1: two users active (mu = (1 + 0.1 + 1) / 2 = 1.05 < 10), p = (0.95, 0.05, 0)."""
    p = water_filling(torch.tensor([[1.0, 4.0]], dtype=torch.float64), 1.0)
    torch.testing.assert_close(p, torch.tensor([[0.125, 0.875]], dtype=torch.float64))
    p = water_filling(torch.tensor([[10.0, 1.0, 0.1]], dtype=torch.float64), 1.0)
    torch.testing.assert_close(p, torch.tensor([[0.95, 0.05, 0.0]], dtype=torch.float64))


def test_rzf_is_the_typed_mmse_formula():
    """F = H^H (H H^H + (K sigma^2 / P) I)^{-1} scaled to tr(F F^H) = P (Peel, Hochwald, Swindlehurst 2005), in
    numpy, for K < M and K > M."""
    from ris_thz.beamforming.linear import rzf

    for K, M in ((2, 4), (5, 3)):
        h = torch.randn(3, K, M, dtype=C128, generator=make_generator(K))
        P, noise = 2.0, 0.5
        got = rzf(h, P, noise).numpy()
        for b in range(3):
            H = h[b].numpy()
            F = H.conj().T @ np.linalg.inv(H @ H.conj().T + K * noise / P * np.eye(K))
            np.testing.assert_allclose(got[b], F * np.sqrt(P / np.sum(np.abs(F) ** 2)), rtol=1e-10, atol=1e-12)


def test_rcg_rzf_precoder_is_rzf_at_the_returned_phases():
    """precoder="rzf", no WMMSE polish, no theta = 1 floor: F is the typed RZF formula at the returned phases, the
    rate is the twin-computed one, and the ascent improved on its start."""
    ch = iid(B=3, M=3, K=4, N=(6,), seed=4, dtype=C128)
    bf = solve("rcg", ch, power=10.0, restarts=1, max_iters=15, precoder="rzf", polish_iters=0,
               theta_one_floor=False, seed=0)
    assert bf.info["precoder"] == "rzf"
    h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases).numpy()
    for b in range(3):
        F = h[b].conj().T @ np.linalg.inv(h[b] @ h[b].conj().T + 4 * 1.0 / 10.0 * np.eye(4))
        np.testing.assert_allclose(bf.F[b].numpy(), F * np.sqrt(10.0 / np.sum(np.abs(F) ** 2)), rtol=1e-6,
                                   atol=1e-9)
        G = np.abs(h[b] @ bf.F[b].numpy()) ** 2
        rate = sum(np.log2(1 + G[k, k] / (G[k].sum() - G[k, k] + 1.0)) for k in range(4))
        assert float(bf.sum_rate[b]) == pytest.approx(rate, rel=1e-9)
    assert bool((bf.history[-1] > bf.history[0] + 0.1).all())


@pytest.mark.parametrize("opts", [dict(extrapolate=False), dict(restarts=3, keep=2, prune_after=1),
                                  dict(restarts=2, prune_after=0), dict(phase_update="mm", max_iters=400)])
def test_ao_options_reach_the_rank_one_optimum(opts):
    """AO without extrapolation, keeping 2 restarts, never pruning, or with the MM phase step: every variant still
    reaches the closed-form rank-one optimum M prod N_i^2 prod beta_i^2 (the options change the path, not the
    answer)."""
    B, M, P = 4, 4, 0.5
    Ns, betas = (6, 5), (1e-3, 3e-2, 2e-2)
    ch = _rank_one(B, M, Ns, betas)
    bf = solve("ao", ch, power=P, **{"restarts": 1, "screen": 1, "max_iters": 200, "seed": 1, **opts})
    bound = M * math.prod(n * n for n in Ns) * math.prod(b * b for b in betas)
    gain = (2.0 ** bf.sum_rate - 1) * 1e-9 / P
    assert (gain >= 0.99 * bound).all() and (gain <= bound * (1 + 1e-9)).all()
    if opts.get("extrapolate") is False:
        assert bf.info["accepted_extrapolations"] == 0


def test_ao_argument_errors_name_the_option():
    ch = iid(B=2, M=4, K=2, N=(4,))
    for opts, key in ((dict(keep=0), "keep"), (dict(prune_after=-1), "prune_after"), (dict(max_iters=-1), "max_iters"),
                      (dict(phase_update="newton"), "phase_update"), (dict(restarts=0), "restarts")):
        with pytest.raises(ValueError, match=f"^{key}:"):
            solve("ao", ch, power=1.0, **opts)
