"""Single-user alignment (``ris_thz.beamforming.alignment``, solver ``align``): closed-form optimum, monotone
ascent, and the best-of-K selection against a brute-force twin."""

from __future__ import annotations

import pytest
import torch

from ris_thz.beamforming import solve
from ris_thz.beamforming.alignment import user_alignment
from ris_thz.beamforming.wmmse import wmmse
from ris_thz.channel import make_generator, sample_channels
from ris_thz.channel.config import ScenarioConfig
from ris_thz.system import cascaded_channel, sum_rate


def _cn(*shape, gen):
    return torch.complex(torch.randn(*shape, generator=gen), torch.randn(*shape, generator=gen)) / 2 ** 0.5


def test_one_round_is_the_closed_form_optimum_for_a_single_antenna_single_hop():
    # M = 1, I = 1, no direct link: h_k = theta^T diag(g_k) H_1 is a scalar, max |h_k| over |theta| = 1 is
    # sum_n |g_kn H_n| (all terms co-phased), reached in one round from theta = 1
    gen = make_generator(0)
    B, K, N = 5, 3, 16
    H, g = _cn(B, N, 1, gen=gen), _cn(B, K, N, gen=gen)
    w = torch.zeros(B, K, 1, dtype=H.dtype)
    _, gain = user_alignment([H], g, w, rounds=1)
    optimum = (g.abs() * H[..., 0].abs().unsqueeze(1)).sum(-1).square()
    torch.testing.assert_close(gain, optimum.to(gain.dtype), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("hops", [1, 2])
def test_every_round_never_lowers_the_single_user_gain(hops):
    cfg = ScenarioConfig(kind="iid", num_hops=hops, users=3, antennas=4, ris_elements=8, snr_db=10.0)
    ch = sample_channels(cfg, 6, generator=make_generator(4))
    gains = [user_alignment(ch.H, ch.g, ch.w, rounds=r)[1] for r in range(6)]
    for before, after in zip(gains, gains[1:]):
        assert bool((after >= before * (1 - 1e-5)).all())
    assert bool((gains[-1] > gains[0]).all())  # and it does something
    phases, _ = user_alignment(ch.H, ch.g, ch.w, rounds=3)
    for p in phases:
        torch.testing.assert_close(p.abs(), torch.ones(p.shape), atol=1e-5, rtol=0)


def test_align_solver_is_the_best_user_of_its_chains_brute_force():
    cfg = ScenarioConfig(kind="iid", num_hops=1, users=3, antennas=4, ris_elements=8, snr_db=0.0)
    ch = sample_channels(cfg, 4, generator=make_generator(7))
    noise = ch.noise_tensor()
    res = solve("align", ch, power=1.0, rounds=4, precoder="wmmse")
    chains, _ = user_alignment(ch.H, ch.g, ch.w, rounds=4)
    per_user = []
    for k in range(ch.num_users):
        h = cascaded_channel(ch.H, ch.g, ch.w, [c[:, k] for c in chains])
        per_user.append(sum_rate(h, wmmse(h, 1.0, noise)[0], noise))
    torch.testing.assert_close(res.sum_rate, torch.stack(per_user, -1).max(-1).values, rtol=1e-4, atol=1e-4)
    h = cascaded_channel(ch.H, ch.g, ch.w, res.phases)  # the returned action achieves the reported rate
    torch.testing.assert_close(sum_rate(h, res.F, noise), res.sum_rate, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="rounds"):
        solve("align", ch, power=1.0, rounds=-1)
    with pytest.raises(ValueError, match="precoder"):
        solve("align", ch, power=1.0, precoder="nope")


def test_align_shortlist_solves_only_the_best_screened_chains_brute_force():
    """shortlist=s < K: the s chains with the best 3-step-WMMSE rate are solved with the full WMMSE and the best
    of those wins (recomputed by hand); shortlist >= K is the all-K rule exactly."""
    from ris_thz.beamforming.wmmse import unrolled_wmmse

    cfg = ScenarioConfig(kind="iid", num_hops=2, users=6, antennas=4, ris_elements=8, snr_db=10.0)
    ch = sample_channels(cfg, 5, generator=make_generator(11))
    noise = ch.noise_tensor()
    chains, _ = user_alignment(ch.H, ch.g, ch.w, rounds=3)
    screen, full = [], []
    for k in range(ch.num_users):
        h = cascaded_channel(ch.H, ch.g, ch.w, [c[:, k] for c in chains])
        hn = h / noise.sqrt().reshape(-1, 1, 1)  # the solver's normalised problem: unit power and noise
        screen.append(sum_rate(hn, unrolled_wmmse(hn, 3), 1.0))
        full.append(sum_rate(h, wmmse(h, 1.0, noise)[0], noise))
    screen, full = torch.stack(screen, -1), torch.stack(full, -1)
    top = screen.topk(2, dim=-1).indices
    want = full.gather(-1, top).max(-1).values
    res = solve("align", ch, power=1.0, rounds=3, shortlist=2)
    torch.testing.assert_close(res.sum_rate, want, rtol=1e-4, atol=1e-4)
    every = solve("align", ch, power=1.0, rounds=3, shortlist=0)
    torch.testing.assert_close(every.sum_rate, full.max(-1).values, rtol=1e-4, atol=1e-4)
    same = solve("align", ch, power=1.0, rounds=3, shortlist=6)
    assert torch.equal(same.sum_rate, every.sum_rate)
    with pytest.raises(ValueError, match="shortlist"):
        solve("align", ch, power=1.0, shortlist=-1)


def test_chain_sum_rates_score_every_chain_for_all_users_brute_force():
    from ris_thz.beamforming.alignment import chain_sum_rates
    from ris_thz.beamforming.linear import rzf

    cfg = ScenarioConfig(kind="iid", num_hops=2, users=3, antennas=4, ris_elements=6, snr_db=0.0)
    ch = sample_channels(cfg, 3, generator=make_generator(9))
    chains, _ = user_alignment(ch.H, ch.g, ch.w, rounds=2)
    rates = chain_sum_rates(ch.H, ch.g, ch.w, chains)
    for b in range(ch.batch_size):
        for k in range(ch.num_users):
            h = cascaded_channel([H[b:b + 1] for H in ch.H], ch.g[b:b + 1], ch.w[b:b + 1], [c[b:b + 1, k] for c in chains])
            expected = sum_rate(h, rzf(h, 1.0, 1.0), 1.0)
            torch.testing.assert_close(rates[b, k], expected[0], rtol=1e-5, atol=1e-6)
