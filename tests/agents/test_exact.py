"""Exact differentiable sum-rate objective (ris_thz.agents.exact): gradients, precoders, training step."""

from __future__ import annotations

import pytest
import torch

from ris_thz.agents.exact import (check_precoder_name, differentiable_precoder, feasible_action, feasible_sum_rate,
                                  sumrate_update)
from ris_thz.beamforming.linear import rzf
from ris_thz.beamforming.wmmse import wmmse
from ris_thz.envs import make_env
from ris_thz.system import cascaded_channel, normalize_power, project_unit_modulus, sum_rate

from envcfg import env_cfg


def make_cfg(*, hops=1, users=2, antennas=3, n=4, num_envs=3, seed=0, kind="iid", dtype="complex128", **env):
    env.setdefault("normalization", "none")
    env.setdefault("keep_state", True)
    env.setdefault("dtype", "float64" if dtype == "complex128" else "float32")
    return env_cfg(hops=hops, users=users, antennas=antennas, n=n, num_envs=num_envs, seed=seed, kind=kind,
                   scenario=dict(dtype=dtype), **env)


def _fd_check(env, precoder, seed=0, eps=1e-4):
    base = env.base_env
    env.reset()
    gen = torch.Generator().manual_seed(seed)
    a = torch.randn(base.batch_size[0], base.action_dim, generator=gen, dtype=torch.float64, requires_grad=True)
    rate = feasible_sum_rate(base, a, precoder)
    (grad,) = torch.autograd.grad(rate.sum(), a)
    # central differences on 12 random coordinates (env b's rate depends on row b only); eps = 1e-4 balances
    # truncation (eps^2) against round-off amplified by the RZF Gram inverse
    idx = torch.randperm(base.action_dim, generator=gen)[:12]
    for j in idx.tolist():
        e = torch.zeros_like(a)
        e[:, j] = eps
        with torch.no_grad():
            fd = (feasible_sum_rate(base, a + e, precoder) - feasible_sum_rate(base, a - e, precoder)) / (2 * eps)
        torch.testing.assert_close(grad[:, j], fd, rtol=1e-5, atol=1e-7)
    assert grad.abs().max() > 1e-3  # not a vacuous zero gradient


@pytest.mark.parametrize("precoder", ["env", "rzf", "zf_wf", "mrt", "wmmse3"])
@pytest.mark.parametrize("hops", [1, 2])
def test_gradient_matches_finite_differences_phases_mode(precoder, hops):
    env = make_env(make_cfg(hops=hops, action_mode="phases", phases_precoder="rzf"))
    _fd_check(env, precoder)


def test_gradient_matches_finite_differences_full_mode():
    env = make_env(make_cfg(hops=2, action_mode="full"))
    _fd_check(env, "env")


def test_env_precoder_equals_the_env_reward():
    env = make_env(make_cfg(hops=2, action_mode="phases", phases_precoder="zf_wf", dtype="complex64"))
    td = env.reset()
    a = torch.randn(env.base_env.batch_size[0], env.base_env.action_dim, generator=torch.Generator().manual_seed(1))
    rate = feasible_sum_rate(env.base_env, a)
    td.set("action", a)
    reward = env.step(td).get(("next", "reward")).squeeze(-1)
    torch.testing.assert_close(rate, reward)


def test_independent_recomputation_of_the_objective():
    """feasible_sum_rate with a named precoder == sum rate of (|theta| = 1, that precoder) computed by hand."""
    env = make_env(make_cfg(hops=1, users=3, antennas=4, n=5, action_mode="phases", phases_precoder="rzf"))
    env.reset()
    base = env.base_env
    ch = base.channels()
    a = torch.randn(base.batch_size[0], base.action_dim, generator=torch.Generator().manual_seed(2),
                    dtype=torch.float64)
    n = base.Ns[0]
    theta = project_unit_modulus(torch.complex(a[:, :n], a[:, n:]))  # 'blocks' layout: [Re, Im]
    h = cascaded_channel(ch.H, ch.g, ch.w, [theta])
    noise = ch.noise_tensor()
    F_rzf = rzf(h, base.power, noise)
    torch.testing.assert_close(feasible_sum_rate(base, a, "rzf"), sum_rate(h, F_rzf, noise))
    F_w, _ = wmmse(h, base.power, noise, F0=F_rzf, max_iters=4, tol=-1.0)  # tol < 0: exactly 4 iterations
    torch.testing.assert_close(feasible_sum_rate(base, a, "wmmse4"), sum_rate(h, F_w, noise))


def test_unrolled_wmmse_is_monotone_and_scale_invariant():
    gen = torch.Generator().manual_seed(3)
    h = torch.randn(16, 3, 4, dtype=torch.complex128, generator=gen) * 1e-6
    P, noise = 10.0, torch.full((16,), 4e-11, dtype=torch.float64)
    prev = None
    for name in ["rzf", "wmmse1", "wmmse3", "wmmse10"]:
        F = differentiable_precoder(name, h, P, noise)
        torch.testing.assert_close(F.abs().square().sum((-2, -1)), torch.full((16,), P, dtype=torch.float64))
        r = sum_rate(h, F, noise)
        if prev is not None:
            assert bool((r >= prev - 1e-9).all())
        prev = r
    # the same SINRs for the channel scaled by c and the noise by c^2
    F1 = differentiable_precoder("wmmse3", h, P, noise)
    F2 = differentiable_precoder("wmmse3", 1e3 * h, P, 1e6 * noise)
    torch.testing.assert_close(sum_rate(h, F1, noise), sum_rate(1e3 * h, F2, 1e6 * noise))


def test_bad_precoder_names_raise():
    for bad in ["wmmse", "wmmse-1", "zf2", ""]:
        with pytest.raises(ValueError, match="precoder"):
            check_precoder_name(bad)
    assert check_precoder_name("wmmse12") == "wmmse12"


def test_feasible_action_is_feasible():
    env = make_env(make_cfg(hops=2, action_mode="phases", dtype="complex64"))
    env.reset()
    base = env.base_env
    a = torch.randn(base.batch_size[0], base.action_dim) * 5
    F, theta, h = feasible_action(base, a, "wmmse2")
    torch.testing.assert_close(F.abs().square().sum((-2, -1)), torch.full((3,), base.power), rtol=1e-4, atol=1e-4)
    for t in theta:
        torch.testing.assert_close(t.abs(), torch.ones_like(t.abs()))


class _Linear(torch.nn.Module):
    """Channel-independent policy: a learned action vector (checks the update plumbing)."""

    def __init__(self, dim):
        super().__init__()
        self.a = torch.nn.Parameter(torch.randn(dim, generator=torch.Generator().manual_seed(0)))

    def forward(self, td):
        td.set("action", self.a.expand(td.batch_size[0], -1))
        return td


def test_sumrate_update_steps_and_reports():
    torch.manual_seed(0)
    env = make_env(make_cfg(hops=1, action_mode="phases", dtype="complex64", num_envs=32))
    pol = _Linear(env.base_env.action_dim)
    opt = torch.optim.Adam(pol.parameters(), lr=1e-2)
    before = pol.a.detach().clone()
    out = sumrate_update(env, pol, opt, grad_clip=0.5, precoder="wmmse1")
    assert set(out) == {"loss", "sum_rate", "grad_norm"}
    assert out["loss"] == pytest.approx(-out["sum_rate"])
    assert out["grad_norm"] > 0
    assert not torch.equal(before, pol.a.detach())
    # clipping bounds the step: Adam's first step moves every coordinate by ~lr at most
    assert (pol.a.detach() - before).abs().max() <= 1e-2 + 1e-6
