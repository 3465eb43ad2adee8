"""The training benchmark's yardstick (benchmarks/handwritten_ddpg.py) is a correct DDPG update, and its maths
floor measures that same update."""

from __future__ import annotations

import copy

import pytest
import torch

from benchmarks import handwritten_ddpg
from benchmarks.handwritten_ddpg import Learner, update_floor


def _batch(obs_dim: int, action_dim: int, n: int = 8, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    return (torch.randn(n, obs_dim, generator=gen), 2 * torch.rand(n, action_dim, generator=gen) - 1,
            torch.randn(n, 1, generator=gen), torch.randn(n, obs_dim, generator=gen))


@pytest.mark.parametrize("gamma", [0.0, 0.9])
def test_learner_critic_step_descends_the_td_loss(gamma):
    """The critic's first step is one Adam step on mean (Q(s, a) - y)^2 with y = r + gamma Q'(s', pi'(s')):
    Adam's first step moves every weight by -lr * sign(gradient), so the moved critic equals that step."""
    torch.manual_seed(0)
    learner = Learner(6, 2, hidden=16, gamma=gamma, lr=1e-3)
    sb, ab, rb, s2b = _batch(6, 2)
    critic0 = copy.deepcopy(learner.critic)
    critic0.train()
    with torch.no_grad():
        y = rb + gamma * learner.critic_t(s2b, learner.actor_t(s2b)) if gamma else rb
    loss = (critic0(sb, ab) - y).pow(2).mean()
    grads = torch.autograd.grad(loss, list(critic0.parameters()))
    learner.update(sb, ab, rb, s2b)
    for p0, g, p1 in zip(critic0.parameters(), grads, learner.critic.parameters()):
        expected = p0.detach() - 1e-3 * torch.sign(g) * (g.abs() > 1e-6)
        moved = g.abs() > 1e-6  # Adam's step ~ lr * g / (|g| + eps): exactly lr only where |g| >> eps
        torch.testing.assert_close(p1.detach()[moved], expected[moved], atol=1e-6, rtol=0)


def test_learner_soft_update_and_adam_choices():
    torch.manual_seed(0)
    learner = Learner(6, 2, hidden=16, gamma=0.0, tau=0.5, adam="foreach")
    target0 = [p.detach().clone() for p in learner.critic_t.parameters()]
    learner.update(*_batch(6, 2))
    for t0, t1, s in zip(target0, learner.critic_t.parameters(), learner.critic.parameters()):
        torch.testing.assert_close(t1.detach(), 0.5 * t0 + 0.5 * s.detach())
    with pytest.raises(KeyError):
        Learner(6, 2, hidden=16, adam="sgd")


def test_loop_and_floor_run():
    out = handwritten_ddpg.run(70, batch=4, warmup=64, T=5, hidden=16, capacity=100)
    assert out["updates"] == 6 and out["env_steps_per_s"] > 0
    ms = update_floor(6, 2, batch=4, hidden=16, gamma=0.9, updates=3, warmup=1)
    assert 0 < ms < 1e4


def test_gpu_script_runs_every_table_on_cpu_at_tiny_sizes(capsys):
    """``make bench-gpu`` has never had a GPU here: its four tables run end to end on the cpu at tiny sizes, and
    without a GPU the cuda form says so and returns nothing."""
    from benchmarks import gpu

    rows = gpu.main(["--device", "cpu", "--quick"])
    assert {r["table"] for r in rows} == {"env", "ao", "train", "learner"}
    assert all(r.get("env_steps_per_s", 1) > 0 and r.get("ms_per_channel", 1) > 0 for r in rows)
    assert next(r for r in rows if r["table"] == "train")["updates_per_s"] > 0
    if not torch.cuda.is_available():
        assert gpu.main([]) == [] and "no CUDA GPU" in capsys.readouterr().out
