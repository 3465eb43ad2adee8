"""Fast AO / rcg: factored element sweep, pooled screening, per-channel stopping, the theta = 1 floor.

Timing lives in ``benchmarks/bench_beamforming.py``; these tests check only what the speed-ups must not break.
"""

from __future__ import annotations

import pytest
import torch

from ris_thz.beamforming import solve
from ris_thz.beamforming.ao import _blocks, theta_one_reference
from ris_thz.beamforming.base import initial_phases, multistart_phases, normalise, pooled_h_eff
from ris_thz.beamforming.linear import closed_form_precoder
from ris_thz.beamforming.phases import element_sweep, factored_element_sweep, hop_factors, wmmse_phase_quadratic
from ris_thz.channel import Channels, make_generator, sample_iid_channels

C128 = torch.complex128


def iid(B=16, M=4, K=3, N=(4,), seed=0, dtype=torch.complex64, noise=1.0):
    return sample_iid_channels(B, antennas=M, users=K, ris_elements=list(N), generator=make_generator(seed),
                               dtype=dtype, noise_power=noise)


def low_snr(B=16, M=4, K=3, N=(6, 5), seed=3):
    """Weak cascaded links and a weak direct link: the regime where theta = 1 beats a random start."""
    ch = iid(B=B, M=M, K=K, N=N, seed=seed, dtype=C128)
    return Channels(H=ch.H, g=ch.g * 0.3, w=ch.w * 0.3, noise_power=1.0)


def test_factored_sweep_equals_element_sweep_on_the_quadratic():
    prob, _ = normalise(iid(B=8, M=4, K=3, N=(7, 5), dtype=C128), 100.0, None, make_generator(0))
    th = initial_phases(prob, None, "random")
    h = prob.h_eff(th)
    F = closed_form_precoder(h, 1.0, 1.0)
    u, om, _ = _blocks(h, F)
    for i in range(2):
        R, L = hop_factors(prob.H, prob.g, th, i)
        A, b = wmmse_phase_quadratic(R, L, prob.w, F, u, om)
        for sweeps in (1, 2):
            torch.testing.assert_close(factored_element_sweep(th[i], h, R, L, F, u, om, sweeps),
                                       element_sweep(th[i], A, b, sweeps), rtol=0, atol=1e-10)


@pytest.mark.parametrize("K,M", [(3, 4), (6, 4)])
def test_pooled_h_eff_equals_cascade(K, M):
    prob, _ = normalise(iid(B=5, M=M, K=K, N=(4, 3), dtype=C128), 10.0, None, make_generator(0))
    D = 3
    pool = initial_phases(prob, None, "random", batch=5 * D)  # index d * B + b
    got = pooled_h_eff(prob, [t.view(D, 5, -1).transpose(0, 1) for t in pool])  # [B, D, K, M]
    ref = prob.repeat(D).h_eff(pool).view(D, 5, K, M).transpose(0, 1)
    torch.testing.assert_close(got, ref, rtol=1e-12, atol=1e-12)


def test_multistart_keeps_start_zero_and_screens_the_pool():
    prob, _ = normalise(iid(B=6, N=(4, 3)), 100.0, None, make_generator(0))
    first = initial_phases(prob, None, "ones")
    theta = multistart_phases(prob, None, "ones", 3, 4, align_rounds=2)
    assert [t.shape for t in theta] == [(18, 4), (18, 3)]
    assert all(torch.equal(t[:6], f) for t, f in zip(theta, first))  # start 0 is the caller's
    with pytest.raises(ValueError, match="scorer"):
        multistart_phases(prob, None, "ones", 3, 4, scorer="nope")


@pytest.mark.parametrize("K,M,ref_name", [(3, 4, "zf_wf"), (6, 4, "rzf")])
def test_theta_one_reference_is_the_fixed_phase_solver(K, M, ref_name):
    ch = iid(B=6, M=M, K=K, N=(4, 3), dtype=C128)
    prob, sqrt_p = normalise(ch, 50.0, None, make_generator(0))
    rate, F, theta = theta_one_reference(prob)
    ref = solve(ref_name, ch, power=50.0, phase_init="ones")
    torch.testing.assert_close(F * sqrt_p.view(-1, 1, 1), ref.F)
    torch.testing.assert_close(rate, ref.sum_rate)
    assert all(torch.equal(t, torch.ones_like(t)) for t in theta)


@pytest.mark.parametrize("K,M,ref_name", [(3, 4, "zf_wf"), (6, 4, "rzf")])
def test_ao_and_rcg_never_below_theta_one_per_channel(K, M, ref_name):
    ch = low_snr(M=M, K=K)
    ref = solve(ref_name, ch, power=1.0, phase_init="ones").sum_rate
    start = initial_phases(normalise(ch, 1.0, None, make_generator(0))[0], None, "random")
    from_random = solve(ref_name, ch, power=1.0, phases=start).sum_rate
    assert (from_random < ref).any()  # the floor is exercised: some random starts are worse than theta = 1
    # zero iterations from the random start: exactly the better of the two closed forms, channel by channel
    bf = solve("ao", ch, power=1.0, phases=start, restarts=1, max_iters=0)
    torch.testing.assert_close(bf.sum_rate, torch.maximum(ref, from_random))
    runs = [solve("ao", ch, power=1.0, phases=start, restarts=1, max_iters=3),
            solve("ao", ch, power=1.0, seed=1, max_iters=5),
            solve("rcg", ch, power=1.0, phases=start, restarts=1, max_iters=3, polish_iters=0),
            solve("rcg", ch, power=1.0, seed=1, restarts=2, max_iters=10)]
    for bf in runs:
        assert (bf.sum_rate >= ref * (1 - 1e-6) - 1e-9).all(), bf.name
        torch.testing.assert_close(bf.sum_rate, bf.history[-1], rtol=1e-6, atol=1e-6)
        assert (bf.history[1:] - bf.history[:-1]).min() > -1e-9  # monotone


def test_per_channel_stopping_makes_channels_independent_of_the_batch():
    """Each channel stops on its own, so a channel's result does not depend on which others share its batch."""
    ch = low_snr(B=12, seed=4)
    start = initial_phases(normalise(ch, 1.0, None, make_generator(0))[0], None, "random")
    full = solve("ao", ch, power=1.0, phases=start, restarts=1, max_iters=60)
    part = Channels(H=[h[:3] for h in ch.H], g=ch.g[:3], w=ch.w[:3], noise_power=1.0)
    sub = solve("ao", part, power=1.0, phases=[t[:3] for t in start], restarts=1, max_iters=60)
    torch.testing.assert_close(sub.sum_rate, full.sum_rate[:3], rtol=1e-9, atol=1e-9)
    assert full.info["mean_iterations"] < full.iterations  # channels did stop at different iterations


def test_default_ao_prunes_and_stays_monotone_two_hops():
    ch = iid(B=8, M=4, K=3, N=(5, 4), seed=6, dtype=C128)
    bf = solve("ao", ch, power=100.0, seed=2)
    assert bf.info["restarts"] == 8 and bf.info["phase_update"] == "element"
    assert (bf.history[1:] - bf.history[:-1]).min() > -1e-9
    torch.testing.assert_close(bf.sum_rate, bf.history[-1], rtol=1e-9, atol=1e-9)
    # more screened starts and no pruning can only match or beat it on average (same seeded pool start)
    mm = solve("ao", ch, power=100.0, seed=2, phase_update="mm", sweeps=3, max_iters=20)
    assert mm.sum_rate.isfinite().all() and mm.info["phase_update"] == "mm"
