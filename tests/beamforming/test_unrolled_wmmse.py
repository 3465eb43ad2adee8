"""wmmse<T>: T unrolled WMMSE steps from RZF (the learners' differentiable precoder, env.phases_precoder)."""

import torch

from ris_thz.beamforming.linear import rzf
from ris_thz.beamforming.wmmse import unrolled_wmmse
from ris_thz.channel import complex_normal, make_generator
from ris_thz.envs.solvers import precoder_for_phases, unrolled_iterations
from ris_thz.system import sum_rate


def _h(B=32, K=4, M=8, scale=1e-4):
    return complex_normal((B, K, M), make_generator(0), dtype=torch.complex128) * scale


def test_unrolled_wmmse_is_rzf_at_zero_steps_full_power_and_monotone():
    h, P, noise = _h(), 10.0, 1e-8
    torch.testing.assert_close(unrolled_wmmse(h, 0, P, noise), rzf(h, P, noise))
    rates = [sum_rate(h, unrolled_wmmse(h, t, P, noise), noise) for t in range(6)]
    for a, b in zip(rates, rates[1:]):  # each WMMSE block step is an exact minimiser: the rate never drops
        assert bool((b >= a - 1e-9).all())
    assert float(rates[-1].mean()) > float(rates[0].mean()) + 0.05
    F = unrolled_wmmse(h, 3, P, noise)
    torch.testing.assert_close(F.abs().square().sum((-2, -1)), torch.full((32,), P, dtype=torch.float64))


def test_unrolled_wmmse_is_differentiable_and_the_env_uses_it():
    h = _h(B=4).requires_grad_(True)
    sum_rate(h, unrolled_wmmse(h, 3, 10.0, 1e-8), 1e-8).sum().backward()
    assert torch.isfinite(h.grad).all() and float(h.grad.abs().sum()) > 0
    assert unrolled_iterations("wmmse3") == 3 and unrolled_iterations("wmmse") is None
    h0 = _h(B=4)
    torch.testing.assert_close(precoder_for_phases("wmmse3", h0, 10.0, torch.full((4,), 1e-8)),
                               unrolled_wmmse(h0, 3, 10.0, 1e-8))
