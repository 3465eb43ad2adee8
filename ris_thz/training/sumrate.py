"""The critic-free learner: gradient ascent on the exact sum rate of the env's feasible action.

Each update draws a batch of ``num_envs`` channels (``mode=heldout``: fresh draws; ``online``: the fixed pool),
runs the policy once, and steps Adam on -mean C (eq. sys_6) -- the deterministic policy gradient through a
known, differentiable reward (PODS), which is how learned RIS beamformers that generalise are trained
(Jiang et al. 2021). No replay buffer, no exploration, no critic to fit.

Wideband (``scenario.subcarriers`` S > 1): the env's feasible action ties the RIS phases over each
channel's S subcarrier rows and precodes every row (:class:`ris_thz.envs.RISEnv`), so the loss

    L = -(1 / B) sum_b R_b,   R_b = (1 / S) sum_s C_{b,s}(tie(theta_b), F_{b,s})   (bit/s/Hz)

is minus the mean band rate; :func:`ris_thz.agents.exact.sumrate_step` takes the mean over the B S rows, which
is the same number (every channel has S rows). The reported per-channel rate is the band rate
(:func:`ris_thz.system.subcarrier_mean`) and the tracked best F is [B, S, M, K].
"""

from __future__ import annotations

import math
import time

import torch
from omegaconf import OmegaConf

from ..agents.config import SumRateConfig
from ..agents.exact import check_precoder_name, sumrate_step
from ..agents.ddpg import inverse_time_lr
from ..agents.networks import make_actor
from ..envs import unwrap
from ..system import subcarrier_mean
from .ddpg import end_of_step, metrics_row, progress_bar  # one metrics schema and step epilogue for every agent
from .registry import AgentSpec, register_agent
from .policy import at_users
from .resume import env_state, load_env_state
from .state import TrainContext

LR_MODES = ("cosine", "inverse_time", "none")


class SumRateLearner:
    """A policy (TensorDictModule -> "action"), its Adam optimiser and the learning-rate rule."""

    def __init__(self, actor, cfg: SumRateConfig, total_updates: int):
        if cfg.lr <= 0:
            raise ValueError(f"agent.lr: must be > 0, got {cfg.lr}")
        if cfg.lr_decay_mode not in LR_MODES:
            raise ValueError(f"agent.lr_decay_mode: expected one of {list(LR_MODES)}, got {cfg.lr_decay_mode!r}")
        if cfg.grad_clip < 0:
            raise ValueError(f"agent.grad_clip: must be >= 0 (0 = off), got {cfg.grad_clip}")
        check_precoder_name(cfg.precoder)
        self.actor, self.policy, self.cfg = actor, actor, cfg
        self.optimizer = torch.optim.Adam([p for p in actor.parameters() if p.requires_grad], lr=cfg.lr)
        self.total_updates = max(1, int(total_updates))
        self.num_updates = 0

    def learning_rate(self, t: int) -> float:
        """mu_t: cosine from lr to min_lr over the run | lr / (1 + lr_decay t) | constant."""
        c = self.cfg
        if c.lr_decay_mode == "cosine":
            frac = min(t, self.total_updates) / self.total_updates
            return c.min_lr + 0.5 * (c.lr - c.min_lr) * (1.0 + math.cos(math.pi * frac))
        if c.lr_decay_mode == "inverse_time":
            return inverse_time_lr(c.lr, c.lr_decay, t, c.min_lr)
        return c.lr

    def train(self, mode: bool = True) -> None:
        self.actor.train(mode)

    def update(self, env) -> tuple[dict, torch.Tensor, torch.Tensor, list[torch.Tensor]]:
        """One step on fresh channels (:func:`ris_thz.agents.exact.sumrate_step`), then the learning-rate rule:
        (losses, per-channel sum rate [B], F, phases)."""
        loss, rate, F, theta, _ = sumrate_step(env, self.actor, self.optimizer, grad_clip=self.cfg.grad_clip,
                                               precoder=self.cfg.precoder)
        S = int(getattr(unwrap(env), "S", 1))
        if S > 1:  # wideband: rows b S + s -> the band rate [B] and the precoders [B, S, M, K] (module doc)
            rate, F = subcarrier_mean(rate, S), F.reshape(-1, S, *F.shape[1:])
        self.num_updates += 1
        self.set_lrs([self.learning_rate(self.num_updates)])
        return {"loss_actor": loss}, rate, F, theta

    def lrs(self) -> list[float]:
        return [self.optimizer.param_groups[0]["lr"]]

    def set_lrs(self, lrs: list[float]) -> None:
        for group in self.optimizer.param_groups:
            group["lr"] = lrs[0]

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "optimizer": self.optimizer.state_dict(),
                "num_updates": self.num_updates}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.num_updates = int(state["num_updates"])


def make_policy(env, cfg):
    """The actor of ``network=<preset>`` for ``env``: the GNN on the raw channels, or the MLP on
    ``observation`` (unbounded reals; the env projects them)."""
    net = OmegaConf.to_object(cfg.network)
    if net.kind == "gnn":
        from ..agents.gnn import make_gnn_actor

        return make_gnn_actor(env, net)
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    return make_actor(obs_dim, int(env.action_spec.shape[-1]), net)


def build_sumrate(env, cfg, device: torch.device) -> SumRateLearner:
    total = int(cfg.budget.episodes) * int(cfg.budget.episode_steps)
    return SumRateLearner(make_policy(env, cfg).to(device), OmegaConf.to_object(cfg.agent), total)


USERS_SEED_OFFSET = 4049  # the K draws of users_range use their own stream (seed + this)


class UsersRange:
    """``users_range=[lo, hi]``: one env per K, built when K is first drawn (same scenario, the env's
    seed + 1000 K), and K ~ U{lo, ..., hi} per update from a seeded generator. The policy (the equivariant GNN)
    is shared; the run's own env (K = ``users``) serves the updates that draw that K."""

    def __init__(self, cfg, env, device):
        lo, hi = (int(k) for k in cfg.users_range)
        self.lo, self.hi, self.cfg, self.device = lo, hi, cfg, device
        self.envs = {int(cfg.scenario.users): env}
        self.generator = torch.Generator().manual_seed(int(cfg.seed) + USERS_SEED_OFFSET)

    def draw(self) -> tuple[int, object]:
        K = int(torch.randint(self.lo, self.hi + 1, (1,), generator=self.generator))
        if K not in self.envs:
            self._build(K)
        return K, self.envs[K]

    def _build(self, K: int) -> None:
        from ..envs import make_env

        c = self.cfg.copy()
        at_users(c, K)
        c.seed = int(self.cfg.seed) + 1000 * K
        self.envs[K] = make_env(c, device=self.device)

    def state_dict(self) -> dict:
        return {"generator": self.generator.get_state(), "envs": {str(k): env_state(e) for k, e in self.envs.items()}}

    def load_state_dict(self, state: dict) -> None:
        """Rebuild every env the run had drawn and restore its channel stream, and the K draws."""
        self.generator.set_state(state["generator"])
        for key, env_saved in state["envs"].items():
            if int(key) not in self.envs:
                self._build(int(key))
            load_env_state(self.envs[int(key)], env_saved)


def train_sumrate(ctx: TrainContext) -> dict:
    """``budget.episodes x budget.episode_steps`` updates, each on ``num_envs`` channels; the running best
    feasible action per env is tracked (online: that is the result on the pool). With ``users_range`` each
    update draws its K (:class:`UsersRange`); the tracked best covers the updates at K = ``users``."""
    cfg, env, learner, state = ctx.cfg, ctx.env, ctx.learner, ctx.state
    B, T, total = int(env.batch_size[0]), int(cfg.budget.episode_steps), ctx.total_steps
    stats = {"train_steps": 0, "train_updates": 0, "seconds": 0.0}
    t_start = time.perf_counter()
    bar = progress_bar(ctx.progress, total, state.step, ctx.label)
    users = UsersRange(cfg, env, ctx.device) if cfg.get("users_range") else None
    trainer = (ctx.resume_state or {}).get("trainer") or {}
    if "env" in trainer:
        load_env_state(env, trainer["env"])  # the channel stream where it stopped
    if users is not None and "users_range" in trainer:
        users.load_state_dict(trainer["users_range"])
    ctx.trainer_state = lambda: {"env": env_state(env),
                                 **({"users_range": users.state_dict()} if users is not None else {})}
    K_run = int(cfg.scenario.users)
    try:
        learner.train(True)
        while state.step < total:
            K, step_env = users.draw() if users is not None else (K_run, env)
            losses, rate, F, theta = learner.update(step_env)
            state.step += 1
            state.frames += B
            stats["train_steps"] += 1
            stats["train_updates"] += 1
            reward = float(rate.mean())
            state.add_reward(reward)
            state.last_losses = losses
            if K == K_run:  # the tracked best actions have the run's K
                state.best.keep(rate, F, theta)
            episode_end = state.step % T == 0
            if episode_end:
                state.episode += 1
            if state.step % int(cfg.logger.log_interval) == 0 or state.step == total:
                ctx.logger.log(metrics_row(ctx, reward, state.episode_average_reward, losses,
                                           time.perf_counter() - t_start, stats))
            if episode_end:
                state.end_episode()
            if end_of_step(ctx, bar, t_start, reward=reward, losses=losses):
                break
    finally:
        learner.train(False)
        if bar is not None:
            bar.close()
    stats["seconds"] = time.perf_counter() - t_start
    return stats


register_agent(AgentSpec("sumrate", SumRateConfig, build=build_sumrate, train=train_sumrate,
                         description="critic-free: gradient ascent on the exact sum rate of the feasible action"))
