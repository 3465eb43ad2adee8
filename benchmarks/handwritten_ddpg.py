"""The yardstick of the training-loop benchmark: a minimal hand-written PyTorch DDPG, no TorchRL.

The regime of the public hand-written reproductions and of ``agent=ddpg_paper num_envs=1``: the iid single-hop
setting (M = N = K = 4, SNR 30 dB), one env, minibatch W = 16, one update (critic, actor, soft target update)
per env step, gamma = 0.99, tau = 1e-3, Adam (torch's default implementation), Gaussian exploration annealed
from 0.2, the paper's widths (``network=paper``: two hidden layers of 512 with batch norm; ReLU / tanh actor,
tanh critic, the action joining the critic at its second layer). The reward is the project's env maths on the
same kind of channels (:func:`ris_thz.channel.iid.sample_iid_channels`, :mod:`ris_thz.system`: unit-modulus
phases, tr(FF^H) = P_t, the sum rate); the state is (F_prev, theta_prev, channels) as real features (136 reals).
The replay is a pre-allocated tensor ring with uniform index sampling (the cheapest plain-torch choice).

    python -m benchmarks.handwritten_ddpg [--steps 600]
"""

from __future__ import annotations

import argparse
import copy
import time

import torch
from torch import nn

from ris_thz.channel.iid import sample_iid_channels
from ris_thz.system import cascaded_channel, normalize_power, project_unit_modulus, user_rates

M = N = K = 4
SNR_DB = 30.0


class Actor(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int, hidden: int = 512):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(obs_dim, hidden), nn.ReLU(), nn.BatchNorm1d(hidden),
                                  nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, action_dim), nn.Tanh())

    def forward(self, s):
        return self.body(s)


class Critic(nn.Module):
    def __init__(self, obs_dim: int, action_dim: int, hidden: int = 512):
        super().__init__()
        self.head = nn.Sequential(nn.Linear(obs_dim, hidden), nn.Tanh(), nn.BatchNorm1d(hidden))
        self.body = nn.Sequential(nn.Linear(hidden + action_dim, hidden), nn.Tanh(), nn.Linear(hidden, 1))

    def forward(self, s, a):
        return self.body(torch.cat([self.head(s), a], -1))


class Env:
    """One iid single-hop system: fixed channels within an episode of ``T`` steps, reward = sum rate."""

    def __init__(self, T: int, seed: int = 0):
        self.T, self.power, self.gen = T, 10.0 ** (SNR_DB / 10.0), torch.Generator().manual_seed(seed)
        self.reset()

    def reset(self) -> torch.Tensor:
        ch = sample_iid_channels(1, antennas=M, users=K, ris_elements=[N], generator=self.gen)
        self.H, self.g, self.w, self.t = ch.H[0][0], ch.g[0], ch.w[0], 0
        self.F = normalize_power(torch.ones(M, K, dtype=torch.complex64), self.power)
        self.theta = torch.ones(N, dtype=torch.complex64)
        self.static = torch.cat([torch.view_as_real(x).reshape(-1) for x in (self.H, self.g, self.w)])
        return self.state()

    def state(self) -> torch.Tensor:
        return torch.cat([torch.view_as_real(self.F).reshape(-1), torch.view_as_real(self.theta).reshape(-1),
                          self.static])

    def step(self, action: torch.Tensor):
        F_raw = torch.view_as_complex(action[: 2 * M * K].reshape(M, K, 2).contiguous())
        theta = project_unit_modulus(torch.view_as_complex(action[2 * M * K:].reshape(N, 2).contiguous()))
        F = normalize_power(F_raw, self.power)
        h_eff = cascaded_channel([self.H], self.g, self.w, [theta])
        reward = user_rates(h_eff, F, 1.0).sum(-1)
        self.F, self.theta, self.t = F, theta, self.t + 1
        done = self.t >= self.T
        return self.state(), reward, done


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for t, s in zip(target.parameters(), source.parameters()):
            t.mul_(1.0 - tau).add_(s, alpha=tau)


class Learner:
    """Actor, critic, their targets and Adam: one DDPG update (critic, then actor, then the soft target update).

    ``adam``: ``default`` (torch's CPU default, the yardstick's), ``foreach`` (the app's default) or ``fused``;
    ``gamma = 0`` skips the target
    forward passes (r + 0 * Q' = r), as the app's default agent does, so the floor below compares like with like.
    """

    def __init__(self, obs_dim: int, action_dim: int, *, hidden: int = 512, lr: float = 1e-3, gamma: float = 0.99,
                 tau: float = 1e-3, adam: str = "default"):
        self.actor, self.critic = Actor(obs_dim, action_dim, hidden), Critic(obs_dim, action_dim, hidden)
        self.actor_t, self.critic_t = copy.deepcopy(self.actor), copy.deepcopy(self.critic)
        kw = {"default": {}, "foreach": {"foreach": True}, "fused": {"fused": True}}[adam]
        self.opt_a = torch.optim.Adam(self.actor.parameters(), lr=lr, **kw)
        self.opt_c = torch.optim.Adam(self.critic.parameters(), lr=lr, **kw)
        self.gamma, self.tau = gamma, tau

    def update(self, sb, ab, rb, s2b) -> None:
        self.actor.train()
        self.critic.train()
        if self.gamma == 0:
            y = rb
        else:
            with torch.no_grad():  # truncation only (never terminated): always bootstrap
                y = rb + self.gamma * self.critic_t(s2b, self.actor_t(s2b))
        loss_c = (self.critic(sb, ab) - y).pow(2).mean()
        self.opt_c.zero_grad()
        loss_c.backward()
        self.opt_c.step()
        loss_a = -self.critic(sb, self.actor(sb)).mean()
        self.opt_a.zero_grad()
        loss_a.backward()
        self.opt_a.step()
        soft_update(self.actor_t, self.actor, self.tau)
        soft_update(self.critic_t, self.critic, self.tau)


def run(steps: int, *, batch: int = 16, warmup: int = 64, T: int = 20, seed: int = 0, gamma: float = 0.99,
        tau: float = 1e-3, lr: float = 1e-3, capacity: int = 100_000, adam: str = "default",
        hidden: int = 512) -> dict:
    """``steps`` env + update steps (updates start after ``warmup`` random steps); returns steps/s."""
    torch.manual_seed(seed)
    env = Env(T, seed)
    obs_dim, action_dim = 2 * (M * K + N + N * M + K * N + K * M), 2 * (M * K + N)
    learner = Learner(obs_dim, action_dim, hidden=hidden, lr=lr, gamma=gamma, tau=tau, adam=adam)
    S = torch.zeros(capacity, obs_dim)
    A = torch.zeros(capacity, action_dim)
    R = torch.zeros(capacity, 1)
    S2 = torch.zeros(capacity, obs_dim)
    size, ptr, updates = 0, 0, 0
    s = env.state()
    sigma0, sigma1, anneal = 0.2, 0.01, 100_000
    t0 = time.perf_counter()
    for step in range(steps):
        learner.actor.eval()
        with torch.no_grad():
            if step < warmup:
                a = torch.rand(action_dim) * 2 - 1
            else:
                sigma = sigma0 + (sigma1 - sigma0) * min(1.0, step / anneal)
                a = (learner.actor(s.unsqueeze(0))[0] + sigma * torch.randn(action_dim)).clamp(-1, 1)
        s2, r, done = env.step(a)
        S[ptr], A[ptr], R[ptr], S2[ptr] = s, a, r, s2
        ptr, size = (ptr + 1) % capacity, min(size + 1, capacity)
        s = env.reset() if done else s2
        if step >= warmup and size >= batch:
            idx = torch.randint(0, size, (batch,))
            learner.update(S[idx], A[idx], R[idx], S2[idx])
            updates += 1
    seconds = time.perf_counter() - t0
    return {"steps": steps, "updates": updates, "seconds": seconds, "env_steps_per_s": steps / seconds,
            "updates_per_s": updates / seconds}


def update_floor(obs_dim: int, action_dim: int, *, batch: int, hidden: int, gamma: float, adam: str = "default",
                 updates: int = 200, warmup: int = 10, seed: int = 0) -> float:
    """Milliseconds per DDPG update of the bare maths (forward, backward, Adam, soft update) on random data of the
    given sizes: no env, no replay, no logging -- the floor any training loop with these networks pays per
    update on this machine."""
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    learner = Learner(obs_dim, action_dim, hidden=hidden, gamma=gamma, adam=adam)
    sb, s2b = torch.randn(batch, obs_dim, generator=gen), torch.randn(batch, obs_dim, generator=gen)
    ab, rb = 2 * torch.rand(batch, action_dim, generator=gen) - 1, torch.randn(batch, 1, generator=gen)
    for _ in range(warmup):
        learner.update(sb, ab, rb, s2b)
    t0 = time.perf_counter()
    for _ in range(updates):
        learner.update(sb, ab, rb, s2b)
    return (time.perf_counter() - t0) / updates * 1e3


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    args = parser.parse_args(argv)
    out = run(args.steps)
    print(f"hand-written DDPG (1 env, W = 16, UTD 1, widths 512): {out['env_steps_per_s']:.1f} env+update steps/s")
    return out


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
