"""DDPG assembly from TorchRL pieces (style of torchrl's sota-implementations/ddpg ``utils.py``).

``make_agent`` builds actor, critic, ``DDPGLoss`` (+ TD(0) value estimator with ``gamma``), ``SoftUpdate``
(tau), the annealed exploration module, both Adam optimisers and the learning-rate schedule;
``Agent.update`` does one gradient step of critic and actor on a sampled minibatch.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Bounded
from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule
from torchrl.objectives import DDPGLoss, SoftUpdate

from .config import DDPGConfig as AgentConfig
from .config import MLPConfig as NetworkConfig
from .networks import make_actor, make_critic

LR_DECAY_MODES = ("per_step", "per_episode", "weight_decay", "none")


class LRSchedule:
    """The paper's mu^(t) = lambda mu^(t-1), read as mu <- (1 - lambda) mu (see AgentConfig.lr_decay_mode)."""

    def __init__(self, optimizers: list[torch.optim.Optimizer], mode: str, decay: float, min_lr: float):
        if mode not in LR_DECAY_MODES:
            raise ValueError(f"agent.lr_decay_mode: expected one of {list(LR_DECAY_MODES)}, got {mode!r}")
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"agent.lr_decay: expected 0 <= lambda < 1, got {decay}")
        self.optimizers, self.mode, self.factor, self.min_lr = optimizers, mode, 1.0 - decay, min_lr

    def _decay(self) -> None:
        for opt in self.optimizers:
            for group in opt.param_groups:
                group["lr"] = max(self.min_lr, group["lr"] * self.factor)

    def after_update(self) -> None:
        if self.mode == "per_step":
            self._decay()

    def after_episode(self) -> None:
        if self.mode == "per_episode":
            self._decay()

    def lrs(self) -> list[float]:
        return [opt.param_groups[0]["lr"] for opt in self.optimizers]


@dataclass
class Agent:
    actor: TensorDictModule
    critic: TensorDictModule
    exploration: torch.nn.Module
    policy: TensorDictSequential  # actor + exploration noise (what the collector runs)
    loss: DDPGLoss
    target_updater: SoftUpdate
    optim_actor: torch.optim.Optimizer
    optim_critic: torch.optim.Optimizer
    schedule: LRSchedule
    cfg: AgentConfig
    num_updates: int = 0

    def train(self, mode: bool = True) -> None:
        """Batch norm in training mode for updates, running statistics while acting."""
        self.actor.train(mode)
        self.critic.train(mode)

    def _descend(self, loss: torch.Tensor, optim: torch.optim.Optimizer, params) -> None:
        """One gradient step on ``loss`` (with optional gradient-norm clipping)."""
        optim.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(_trainable(params), self.cfg.grad_clip)
        optim.step()

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        cfg = self.cfg
        if cfg.reward_scale != 1.0:
            batch = batch.clone(False)
            batch.set(("next", "reward"), batch.get(("next", "reward")) * cfg.reward_scale)
        # Critic first, then the actor against the updated critic (torchrl sota-implementations/ddpg order).
        loss_value, _ = self.loss.loss_value(batch)
        self._descend(loss_value, self.optim_critic, self.loss.value_network_params)
        loss_actor, _ = self.loss.loss_actor(batch)
        self._descend(loss_actor, self.optim_actor, self.loss.actor_network_params)
        self.num_updates += 1
        if self.num_updates % max(1, cfg.target_update_interval) == 0:
            self.target_updater.step()
        self.schedule.after_update()
        return {"loss_actor": loss_actor.detach(), "loss_value": loss_value.detach()}

    def lrs(self) -> list[float]:
        """Current (actor, critic) learning rates."""
        return self.schedule.lrs()

    def set_lrs(self, lrs: list[float]) -> None:
        for lr, opt in zip(lrs, self.schedule.optimizers):
            for group in opt.param_groups:
                group["lr"] = lr

    # ---- checkpoint state ----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "loss": self.loss.state_dict(),  # actor, critic and both target copies
            "optim_actor": self.optim_actor.state_dict(),
            "optim_critic": self.optim_critic.state_dict(),
            "exploration": self.exploration.state_dict(),
            "num_updates": self.num_updates,
        }

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.optim_actor.load_state_dict(state["optim_actor"])
        self.optim_critic.load_state_dict(state["optim_critic"])
        self.exploration.load_state_dict(state["exploration"])
        self.num_updates = int(state["num_updates"])


def _trainable(params) -> list[torch.Tensor]:
    return [p for p in params.values(True, True) if p.requires_grad]


def validate_agent_config(cfg: AgentConfig) -> None:
    checks = [
        (0.0 <= cfg.gamma <= 1.0, "agent.gamma: expected 0 <= gamma <= 1"),
        (cfg.actor_lr > 0 and cfg.critic_lr > 0, "agent.actor_lr / agent.critic_lr: must be > 0"),
        (0.0 < cfg.tau <= 1.0, "agent.tau: expected 0 < tau <= 1"),
        (cfg.buffer_size >= cfg.batch_size >= 1, "agent.buffer_size >= agent.batch_size >= 1 required"),
        (cfg.updates_per_batch >= 0, "agent.updates_per_batch: must be >= 0"),
        (cfg.target_update_interval >= 1, "agent.target_update_interval: must be >= 1"),
        (cfg.exploration in ("gaussian", "ou"), f"agent.exploration: expected gaussian or ou, got {cfg.exploration!r}"),
        (cfg.exploration_sigma_init >= 0 and cfg.exploration_sigma_end >= 0, "agent.exploration_sigma_*: must be >= 0"),
    ]
    for ok, msg in checks:
        if not ok:
            raise ValueError(msg)


def make_agent(obs_dim: int, action_dim: int, agent_cfg: AgentConfig, net_cfg: NetworkConfig,
               *, num_envs: int, device: torch.device) -> Agent:
    """Actor, critic, loss, target updater, exploration, optimisers and LR schedule on ``device``."""
    validate_agent_config(agent_cfg)
    actor = make_actor(obs_dim, action_dim, net_cfg).to(device)
    critic = make_critic(obs_dim, action_dim, net_cfg).to(device)

    # The actor's reals live in [-1, 1] (tanh): noise is added there and clipped back into that box; the env's
    # projection turns any reals into a feasible (F, Phi).
    bound = 1.0 if net_cfg.actor_output == "tanh" else 1e6
    spec = Bounded(-bound, bound, shape=(action_dim,), device=device)
    annealing_steps = max(1, agent_cfg.exploration_annealing_frames // max(1, num_envs))  # step() per env step
    if agent_cfg.exploration == "gaussian":
        exploration = AdditiveGaussianModule(
            spec=spec, sigma_init=agent_cfg.exploration_sigma_init, sigma_end=agent_cfg.exploration_sigma_end,
            annealing_num_steps=annealing_steps, safe=True, device=device,
        )
    else:  # Ornstein-Uhlenbeck: needs `is_init` from an InitTracker transform in the env
        exploration = OrnsteinUhlenbeckProcessModule(
            spec=spec, eps_init=1.0, eps_end=agent_cfg.exploration_sigma_end / max(agent_cfg.exploration_sigma_init, 1e-12),
            annealing_num_steps=annealing_steps, sigma=agent_cfg.exploration_sigma_init, safe=True, device=device,
        )
    policy = TensorDictSequential(actor, exploration)

    loss = DDPGLoss(actor, critic, loss_function="l2", delay_actor=True, delay_value=True)
    loss.make_value_estimator(gamma=agent_cfg.gamma)
    target_updater = SoftUpdate(loss, tau=agent_cfg.tau)

    wd = agent_cfg.lr_decay if agent_cfg.lr_decay_mode == "weight_decay" else 0.0
    optim_actor = torch.optim.Adam(_trainable(loss.actor_network_params), lr=agent_cfg.actor_lr, weight_decay=wd)
    optim_critic = torch.optim.Adam(_trainable(loss.value_network_params), lr=agent_cfg.critic_lr, weight_decay=wd)
    schedule = LRSchedule([optim_actor, optim_critic], agent_cfg.lr_decay_mode, agent_cfg.lr_decay, agent_cfg.min_lr)
    return Agent(actor, critic, exploration, policy, loss, target_updater, optim_actor, optim_critic, schedule,
                 agent_cfg)
