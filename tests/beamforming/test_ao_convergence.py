"""AO converges where the per-iteration stopping rule stopped on a plateau: the line search along the AO move,
the windowed stopping rule, the margin pruning of the restarts, rotated starts for non-ideal hardware.

References are independent of AO: for one user the sum rate with the optimal (MRT) precoder is
log2(1 + P ||h(theta)||^2 / sigma^2), maximised here by exact coordinate ascent on ||h||^2 (closed-form element
step, typed below from the cascade); for two users the manifold ascent ``rcg`` (8 restarts, 400 iterations, no
early stop).
"""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir

from ris_thz.beamforming import solve
from ris_thz.beamforming.ao import (_blocks, _precoder_step, alternating_optimisation, pruning_survivors)
from ris_thz.beamforming.base import (best_rotations, multistart_phases, normalise, pooled_h_eff, rzf_normalised,
                                      sum_rate_normalised)
from ris_thz.beamforming.linear import rzf
from ris_thz.beamforming.wmmse import wmmse_precoder_step
from ris_thz.channel import Channels, as_scenario_config, make_generator, sample_channels, sample_iid_channels
from ris_thz.channel import tx_power_w
from ris_thz.channel.ris_hardware import RISHardware
from ris_thz.config import CONF_DIR
from ris_thz.system import feasible_phases, sum_rate

torch.set_num_threads(1)
C128 = torch.complex128


def strong_direct_link(users: int, pick: list[int], seed: int = 11) -> Channels:
    """Rayleigh I = 2, M = 4, N = (8, 6), direct link 10x (variance 100 against ~48 for the cascade), the
    channels ``pick`` of a seeded draw of 64; P / sigma^2 = 10 (used with power=10)."""
    ch = sample_iid_channels(64, antennas=4, users=users, ris_elements=[8, 6], generator=make_generator(seed),
                             dtype=C128)
    return Channels(H=[h[pick] for h in ch.H], g=ch.g[pick], w=10.0 * ch.w[pick], noise_power=1.0)


def single_user_optimum(ch: Channels, power: float, starts: int = 32, sweeps: int = 200, seed: int = 3) -> torch.Tensor:
    """max over theta of log2(1 + P ||h(theta)||^2) (one user, noise 1) by exact coordinate ascent from
    ``starts`` random phase sets: with every other element fixed, h = a_n theta_n + b_n and ||h||^2 is largest at
    theta_n = exp(j arg(a_n^H b_n)), a_n = g_n (H_I ... theta ... H_1 row n). Returns [B]."""
    B = ch.batch_size
    gen = make_generator(seed)
    H1, H2, g, w = (t.repeat(starts, 1, 1) for t in (ch.H[0], ch.H[1], ch.g, ch.w))
    th1 = torch.polar(torch.ones(B * starts, H1.shape[1], dtype=torch.float64),
                      2 * torch.pi * torch.rand(B * starts, H1.shape[1], generator=gen, dtype=torch.float64))
    th2 = torch.polar(torch.ones(B * starts, H2.shape[1], dtype=torch.float64),
                      2 * torch.pi * torch.rand(B * starts, H2.shape[1], generator=gen, dtype=torch.float64))
    for _ in range(sweeps):
        # hop 1: h = g diag(th2) H2 diag(th1) H1 + w; a_n = (g diag(th2) H2)_n H1[n, :]
        x = (g[:, 0] * th2).unsqueeze(1) @ H2  # [S, 1, N1]
        a = x.transpose(1, 2) * H1  # [S, N1, M], row n = a_n
        h = (a * th1.unsqueeze(-1)).sum(1) + w[:, 0]
        for n in range(a.shape[1]):
            b = h - th1[:, n, None] * a[:, n]
            th1[:, n] = torch.sgn((a[:, n].conj() * b).sum(-1))
            h = b + th1[:, n, None] * a[:, n]
        # hop 2: a_n = g_n (H2 diag(th1) H1)[n, :]
        a = g[:, 0].unsqueeze(-1) * (H2 @ (th1.unsqueeze(-1) * H1))  # [S, N2, M]
        h = (a * th2.unsqueeze(-1)).sum(1) + w[:, 0]
        for n in range(a.shape[1]):
            b = h - th2[:, n, None] * a[:, n]
            th2[:, n] = torch.sgn((a[:, n].conj() * b).sum(-1))
            h = b + th2[:, n, None] * a[:, n]
    rate = torch.log2(1 + power * h.abs().square().sum(-1))
    return rate.view(starts, B).max(0).values


def test_ao_reaches_the_single_user_optimum_where_the_old_rule_stopped_on_a_plateau():
    """Four channels where AO with the per-iteration rule (relative gain < 1e-4 for 3 iterations in a row, one
    early cut of the restarts, chord extrapolation) stopped 2.7-3.6 % below the optimum; now >= 0.995 of it."""
    ch = strong_direct_link(1, [7, 9, 30, 59])
    ref = single_user_optimum(ch, 10.0)
    bf = solve("ao", ch, power=10.0, seed=0)
    assert (bf.sum_rate >= 0.995 * ref).all(), (bf.sum_rate / ref).tolist()
    assert (bf.sum_rate <= ref * (1 + 1e-6)).all()  # the reference is the optimum: nothing goes above it
    assert (bf.history[1:] - bf.history[:-1]).min() > -1e-9  # monotone


def test_ao_reaches_the_manifold_reference_with_two_users():
    """Two users, three channels where the old rule ended 4-7 % below rcg."""
    ch = strong_direct_link(2, [23, 56, 26])
    ref = solve("rcg", ch, power=10.0, seed=0, restarts=8, max_iters=400, tol=0.0).sum_rate
    bf = solve("ao", ch, power=10.0, seed=0)
    assert (bf.sum_rate >= 0.995 * ref).all(), (bf.sum_rate / ref).tolist()
    assert (bf.history[1:] - bf.history[:-1]).min() > -1e-9


def test_one_restart_is_not_retired_on_a_plateau():
    """One restart, default stopping: somewhere its history has 3 iterations in a row with relative gains below
    tol = 1e-4 (where the per-iteration rule retired it), and after them it still climbs by more than 0.1 %."""
    ch = strong_direct_link(1, [7, 9, 30, 59])
    bf = solve("ao", ch, power=10.0, seed=0, restarts=1, theta_one_floor=False)
    hist = bf.history.double()
    gain = (hist[1:] - hist[:-1]) / hist[:-1]
    small = (gain < 1e-4).double()
    run3 = small[:-2] * small[1:-1] * small[2:]  # [T - 3, B]: iterations t, t+1, t+2 all below tol
    climbed = hist[-1] / hist[3:][: run3.shape[0]] > 1.001  # still > 0.1 % to go after them
    assert bool(((run3 > 0) & climbed).any()), "retired on every plateau (or the channels have none)"


def test_exact_iteration_budget_with_tol_zero():
    """tol = 0, any window: exactly max_iters iterations (what refinement / equal-time rely on)."""
    ch = strong_direct_link(1, [7, 9])
    for opts in (dict(tol=0.0), dict(tol=0.0, patience=1), dict(tol=0.0, patience=8)):
        bf = solve("ao", ch, power=10.0, seed=0, restarts=1, max_iters=7, theta_one_floor=False, **opts)
        assert bf.iterations == 7 and bf.history.shape[0] == 8 and bf.info["mean_iterations"] == 7


def test_pruning_schedule_halves_with_a_shrinking_margin():
    """Points prune_after x 2^j; there at most restarts / 2^j survive, within margin / 2^j of the best; the best
    always survives; margin 0 is the single cut to `keep` at prune_after."""
    R, B = 8, 1
    rate = torch.tensor([10.0, 9.9, 9.7, 9.5, 9.3, 9.0, 8.8, 8.0])  # restart r of the one channel
    assert pruning_survivors(rate, R, 2, 3, 1, 0.08) is None  # not a pruning point
    assert pruning_survivors(rate, R, 9, 3, 1, 0.08) is None  # 9 / 3 = 3 is no power of two
    at3 = pruning_survivors(rate, R, 3, 3, 1, 0.08)  # within 8 %: >= 9.2
    assert at3.tolist() == [True] * 5 + [False] * 3
    at6 = pruning_survivors(rate, R, 6, 3, 1, 0.08)  # at most 4, within 4 %: >= 9.6
    assert at6.tolist() == [True] * 3 + [False] * 5
    at12 = pruning_survivors(rate, R, 12, 3, 1, 0.08)  # at most 2, within 2 %: >= 9.8
    assert at12.tolist() == [True, True] + [False] * 6
    at24 = pruning_survivors(rate, R, 24, 3, 1, 0.08)  # the final cut: the best one
    assert at24.tolist() == [True] + [False] * 7
    assert pruning_survivors(rate, R, 48, 3, 1, 0.08) is None  # done
    assert pruning_survivors(rate, R, 3, 3, 1, 0.0).tolist() == [True] + [False] * 7  # margin 0: one cut
    assert pruning_survivors(rate, R, 3, 0, 1, 0.08) is None  # prune_after = 0: never


@pytest.mark.parametrize("K,M", [(3, 6), (6, 3)])
def test_push_through_forms_equal_the_reference_formulas(K, M):
    gen = make_generator(1)
    h = torch.randn(7, K, M, dtype=C128, generator=gen)
    F = torch.randn(7, M, K, dtype=C128, generator=gen)
    u, omega, rate = _blocks(h, F)
    # the normalised problem's noise term sigma^2 ||F||^2 / P with sigma^2 = P = 1
    torch.testing.assert_close(rate, sum_rate(h, F, F.abs().square().sum(dim=(-2, -1))), rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(_precoder_step(h, u, omega), wmmse_precoder_step(h, u, omega, 1.0, 1.0),
                               rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(rzf_normalised(h), rzf(h, 1.0, 1.0), rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(sum_rate_normalised(h, F), sum_rate(h, F, 1.0), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("hw", [RISHardware(amplitude="practical"), RISHardware(phase_bits=2),
                                RISHardware(phase_bits=1, amplitude="practical")])
def test_rotated_pool_is_feasible_and_never_scores_worse(hw):
    ch = sample_iid_channels(5, antennas=4, users=2, ris_elements=[6, 5], generator=make_generator(4), dtype=C128)
    ch = Channels(H=ch.H, g=ch.g, w=ch.w, noise_power=1.0, ris_hardware=hw)
    prob, _ = normalise(ch, 10.0, None, make_generator(0))
    gen = make_generator(2)
    pool = [feasible_phases(torch.polar(torch.ones(5, 9, n, dtype=torch.float64),
                                        6.3 * torch.rand(5, 9, n, generator=gen, dtype=torch.float64)), hw)
            for n in (6, 5)]
    score = lambda h: sum_rate_normalised(h, rzf_normalised(h))  # noqa: E731
    turned, turned_score = best_rotations(prob, pool, score, 16)
    before = score(pooled_h_eff(prob, pool).reshape(45, 2, 4)).view(5, 9)
    after = score(pooled_h_eff(prob, turned).reshape(45, 2, 4)).view(5, 9)
    torch.testing.assert_close(after, turned_score)
    assert (after >= before - 1e-12).all() and (after > before + 1e-6).any()
    for t in turned:  # what the RIS realises
        torch.testing.assert_close(feasible_phases(t, hw), t, rtol=0, atol=1e-12)
    # no rotations: the pool unchanged
    same, _ = best_rotations(prob, pool, score, 1)
    for a, b in zip(same, pool):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-12)
    # the best screened start (start 0 aside) scores at least as well with rotations as without (same draws)
    starts = multistart_phases(normalise(ch, 10.0, None, make_generator(0))[0], None, "random", 4, 4,
                               align_rounds=1, rotations=16)
    plain = multistart_phases(normalise(ch, 10.0, None, make_generator(0))[0], None, "random", 4, 4,
                              align_rounds=1, rotations=1)
    rate = lambda th: score(prob.repeat(4).h_eff(th)).view(4, 5)[1:].max(0).values  # noqa: E731
    assert (rate(starts) >= rate(plain) - 1e-12).all()


def practical_los(distance: float, pick: list[int]) -> tuple[Channels, float]:
    """scenario=paper_aperture, one user, one hop, N = 64, rician_k = 1000, ris_amplitude=practical: the
    channels ``pick`` of a seeded draw of 4."""
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("evaluate", overrides=["scenario=paper_aperture", "hop=1", "users=1", "rician_k=1000",
                                             "ris_elements=64", f"distance={distance}", "ris_amplitude=practical"])
    sc = as_scenario_config(cfg.scenario)
    return sample_channels(sc, 4, generator=make_generator(7))[torch.tensor(pick)], tx_power_w(sc)


def test_practical_amplitude_ao_matches_rcg_from_rotated_starts():
    """Phase-dependent amplitude, N = 64, line of sight: element steps cannot turn the whole profile; from the
    rotated starts AO is within 1 % of the manifold ascent, without them it stays ~9 % below on this channel."""
    ch, P = practical_los(3.0, [1])
    ref = solve("rcg", ch, power=P, seed=0, restarts=4, max_iters=200).sum_rate
    bf = solve("ao", ch, power=P, seed=0)
    assert (bf.sum_rate >= 0.99 * ref).all(), (bf.sum_rate / ref).tolist()
    assert ((bf.history[1:] - bf.history[:-1]) / bf.history[:-1]).min() > -1e-6  # monotone to float32 round-off
    unturned = solve("ao", ch, power=P, seed=0, rotations=1, max_iters=20)  # (it has stalled by then)
    assert (unturned.sum_rate < 0.99 * ref).any()  # the rotated starts are what closes the gap


@pytest.mark.parametrize("opts", [dict(phase_update="mm", sweeps=2), dict(extrapolate=False), dict(restarts=1)])
def test_history_stays_monotone_with_hardware(opts):
    ch = sample_iid_channels(6, antennas=4, users=3, ris_elements=[6, 5], generator=make_generator(8), dtype=C128)
    for hw in (RISHardware(amplitude="practical"), RISHardware(phase_bits=2)):
        hch = Channels(H=ch.H, g=ch.g, w=ch.w, noise_power=1.0, ris_hardware=hw)
        bf = solve("ao", hch, power=30.0, seed=1, max_iters=40, **opts)
        assert (bf.history[1:] - bf.history[:-1]).min() > -1e-9
        torch.testing.assert_close(bf.sum_rate, bf.history[-1], rtol=1e-9, atol=1e-9)
        if opts.get("extrapolate") is False:
            assert bf.info["accepted_extrapolations"] == 0


def test_alternating_optimisation_validates_the_new_options():
    prob, _ = normalise(strong_direct_link(1, [0]), 10.0, None, make_generator(0))
    for kwargs, key in ((dict(prune_margin=1.0), "prune_margin"), (dict(patience=0), "patience"),
                        (dict(rotations=0), "rotations")):
        with pytest.raises(ValueError, match=key):
            alternating_optimisation(prob, **kwargs)
