"""DDPG options (agent.*): inverse-time learning-rate decay, feasible actions (projection at the actor output and
in the replay) and the exact actor gradient. Each default keeps today's DDPG."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from torch import nn

from hydra_cache import compose_cached
from ris_thz.agents.config import AgentConfig, NetworkConfig
from ris_thz.agents.ddpg import LRSchedule, make_agent
from ris_thz.agents.exact import feasible_sum_rate
from ris_thz.agents.networks import FeasibleProjection
from ris_thz.config import CONF_DIR, effective_config
from ris_thz.envs import make_env
from ris_thz.envs.layout import features_to_complex
from ris_thz.training.ddpg import build_ddpg

torch.set_num_threads(1)

SMALL = ["agent=ddpg", "scenario=iid", "hop=1", "users=2", "antennas=4", "ris_elements=8", "budget=smoke", "network=small",
         "network.actor_hidden=[32,32]", "network.critic_hidden=[32,32]", "env.norm_samples=64",
         "agent.batch_size=16", "eval_schemes=[zf_wf]", "logger.log_interval=5"]
B = 16


def _cfg(*overrides):
    return effective_config(compose_cached("train", [*SMALL, *overrides]))


def _env_and_agent(*overrides, seed=0):
    cfg = _cfg(*overrides)
    torch.manual_seed(seed)
    env = make_env(cfg, batch_size=B, device="cpu")
    env.set_seed(seed)
    return env, build_ddpg(env, cfg, torch.device("cpu"))


def _blocks(proj: FeasibleProjection, action: torch.Tensor) -> list[torch.Tensor]:
    """The complex blocks (F in full mode, then every theta_i) of an action in the projection's layout."""
    out, offset = [], 0
    for shape in proj.shapes:
        width = 2 * math.prod(shape)
        out.append(features_to_complex(action[..., offset:offset + width], shape, proj.layout))
        offset += width
    return out


def _transition(obs, action, *, done=False):
    n = obs.shape[0]
    flag = torch.full((n, 1), done, dtype=torch.bool)
    return TensorDict({"observation": obs, "action": action,
                       "next": {"observation": obs, "reward": torch.randn(n, 1), "done": flag, "terminated": flag}},
                      [n])


# ---- a. inverse-time learning-rate decay ------------------------------------------------------------------
def test_inverse_time_decay_follows_mu0_over_one_plus_lambda_t():
    opts = [torch.optim.Adam([nn.Parameter(torch.zeros(1))], lr=lr) for lr in (1e-3, 4e-3)]
    sched = LRSchedule(opts, "inverse_time", 0.25, min_lr=0.0)
    for n in range(1, 9):
        sched.after_update()
        sched.after_episode()  # no effect in this mode
        assert sched.lrs() == pytest.approx([1e-3 / (1 + 0.25 * n), 4e-3 / (1 + 0.25 * n)], rel=1e-12)
    floored = LRSchedule([torch.optim.Adam([nn.Parameter(torch.zeros(1))], lr=1e-3)], "inverse_time", 2.0, 4e-4)
    floored.after_update()  # 1e-3 / 3 < 4e-4: the floor (and lambda >= 1 is allowed in this mode)
    assert floored.lrs() == pytest.approx([4e-4])
    with pytest.raises(ValueError, match="lr_decay"):
        LRSchedule([], "inverse_time", -0.1, 0.0)


def test_inverse_time_through_agent_updates_and_resume():
    torch.manual_seed(0)
    obs, act = torch.randn(32, 12), torch.rand(32, 6) * 2 - 1
    cfg = AgentConfig(batch_size=32, actor_lr=2e-3, critic_lr=1e-3, lr_decay_mode="inverse_time", lr_decay=0.1,
                      min_lr=0.0)
    net = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16])
    agent = make_agent(12, 6, cfg, net, num_envs=1, device=torch.device("cpu"))
    agent.train(True)
    for _ in range(3):
        agent.update(_transition(obs, act))
    assert agent.lrs() == pytest.approx([2e-3 / 1.3, 1e-3 / 1.3])
    resumed = make_agent(12, 6, cfg, net, num_envs=1, device=torch.device("cpu"))
    resumed.load_state_dict(agent.state_dict())
    resumed.set_lrs(agent.lrs())
    resumed.train(True)
    resumed.update(_transition(obs, act))
    assert resumed.lrs() == pytest.approx([2e-3 / 1.4, 1e-3 / 1.4])  # continues at t = 4, not t = 1


# ---- b. feasible actions ----------------------------------------------------------------------------------
@pytest.mark.parametrize("mode,layout", [("phases", "blocks"), ("phases", "interleaved"), ("full", "blocks"),
                                         ("full", "interleaved")])
def test_projection_is_feasible_idempotent_and_the_env_executes_the_same_action(mode, layout):
    env, agent = _env_and_agent(f"env.action_mode={mode}", f"env.layout={layout}", "agent.feasible_actions=true")
    proj = agent.projection
    assert isinstance(proj, FeasibleProjection) and proj.layout == layout and proj.full == (mode == "full")
    raw = torch.randn(B, env.action_spec.shape[-1], generator=torch.Generator().manual_seed(1))
    raw[0, :] = 0.0  # the zero guard: theta -> 1, F -> all-ones
    out = proj(raw)
    blocks = _blocks(proj, out)
    if mode == "full":
        F = blocks.pop(0)
        torch.testing.assert_close(F.abs().square().sum((-2, -1)), torch.ones(B))
    for theta in blocks:
        torch.testing.assert_close(theta.abs(), torch.ones_like(theta.abs()))  # unit-modulus complex pairs
    assert torch.equal(blocks[0][0], torch.ones_like(blocks[0][0]))
    torch.testing.assert_close(proj(out), out)  # idempotent
    # The env's scale-invariant projection executes the same feasible (F, Phi) for the raw and the projected
    # action: same reward (a wrong layout would pair the wrong reals into complex entries).
    env.reset()
    base = env.base_env
    torch.testing.assert_close(feasible_sum_rate(base, out), feasible_sum_rate(base, raw), rtol=1e-5, atol=1e-5)
    # and the actor's own output is that projection
    td = env.reset()
    agent.train(False)
    a = agent.actor(td.select("observation"))["action"]
    torch.testing.assert_close(proj(a), a)
    grad = torch.autograd.grad(feasible_sum_rate(base, a).sum(), next(agent.actor.parameters()))[0]
    assert grad.abs().sum() > 0  # differentiable end to end


def test_feasible_actions_rejects_a_residual_env():
    with pytest.raises(ValueError, match="residual"):
        _env_and_agent("env.residual=true", "agent.feasible_actions=true")


def test_default_has_no_projection_and_stores_the_raw_action():
    env, agent = _env_and_agent()
    assert agent.projection is None and agent.actor.module.projection is None
    act = torch.rand(B, env.action_spec.shape[-1]) * 2 - 1
    data = _transition(torch.randn(B, int(env.observation_spec["observation"].shape[-1])), act)
    assert agent.on_collected(data) is data  # untouched: today's behaviour


def test_training_replay_stores_projected_executed_actions(tmp_path, monkeypatch):
    from ris_thz.training import ddpg as loop
    from ris_thz.training import run

    buffers = []
    original = loop.make_replay_buffer

    def capture(cfg, env, device):
        buffers.append(original(cfg, env, device))
        return buffers[-1]

    monkeypatch.setattr(loop, "make_replay_buffer", capture)
    cfg = _cfg("num_envs=8", "budget.episodes=1", "agent.feasible_actions=true", "agent.exploration_sigma_init=0.5")
    run(cfg, tmp_path, progress=False)
    stored = buffers[0][:]["action"]
    assert stored.shape[0] == 20 * 8  # every frame of the run, random frames included
    proj = FeasibleProjection(layout="blocks", full=False, antennas=4, users=2, ris_elements=[8])
    (theta,) = _blocks(proj, stored)
    torch.testing.assert_close(theta.abs(), torch.ones_like(theta.abs()))
    assert not torch.allclose(stored[:, 0], stored[0, 0])  # the executed (noisy / random) actions, not one point


# ---- c. exact actor gradient ------------------------------------------------------------------------------
def test_exact_actor_gradient_raises_the_sum_rate_on_fixed_channels():
    env, agent = _env_and_agent("agent.actor_gradient=exact", "agent.actor_lr=1e-2", "agent.lr_decay_mode=none")
    obs = env.reset()["observation"]
    agent.fit_whitening(obs)
    act = torch.rand(B, env.action_spec.shape[-1]) * 2 - 1
    data = agent.on_collected(_transition(obs, act))
    agent.train(True)

    def rate():
        with torch.no_grad():
            a = agent.actor(TensorDict({"observation": obs}, [B]))["action"]
            return feasible_sum_rate(env.base_env, a).mean()

    before = rate()
    critic_before = [p.detach().clone() for p in agent.loss.value_network_params.values(True, True)]
    first = agent.update(data)
    torch.testing.assert_close(first["loss_actor"], -before)  # the loss is minus the exact sum rate
    for _ in range(14):
        agent.update(data)
    after = rate()
    assert after > before + 1.0, (float(before), float(after))
    assert any(not torch.equal(a, b) for a, b in zip(critic_before, agent.loss.value_network_params.values(True, True)))


def test_exact_actor_step_is_skipped_when_the_envs_were_reset():
    env, agent = _env_and_agent("agent.actor_gradient=exact")
    obs = env.reset()["observation"]
    act = torch.rand(B, env.action_spec.shape[-1]) * 2 - 1
    data = agent.on_collected(_transition(obs, act, done=True))  # the collector reset every env: new channels
    before = [p.detach().clone() for p in agent.actor.parameters()]
    agent.train(True)
    out = agent.update(data)
    assert math.isnan(float(out["loss_actor"]))
    assert all(torch.equal(a, b) for a, b in zip(before, agent.actor.parameters()))


def test_exact_actor_gradient_in_a_training_run(tmp_path):
    from ris_thz.training import run

    summary = run(_cfg("num_envs=8", "budget.episodes=1", "agent.actor_gradient=exact"), tmp_path, progress=False)
    import csv

    rows = list(csv.DictReader(open(tmp_path / "metrics.csv", newline="")))
    losses = [float(r["loss_actor"]) for r in rows if r["loss_actor"] != "nan"]
    rewards = [float(r["reward"]) for r in rows if r["loss_actor"] != "nan"]
    # the actor loss is minus the exact sum rate of the deterministic action (~ the reward), not -Q (~ 0)
    assert losses and all(abs(-loss - r) < 0.5 * r for loss, r in zip(losses, rewards))
    assert summary["label"] == "ddpg_heldout"


def test_actor_gradient_rejects_unknown_values():
    with pytest.raises(ValueError, match="actor_gradient"):
        make_agent(4, 2, AgentConfig(actor_gradient="sgd"), NetworkConfig(), num_envs=1, device=torch.device("cpu"))
