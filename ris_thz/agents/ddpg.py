"""DDPG assembly from TorchRL pieces (style of torchrl's sota-implementations/ddpg ``utils.py``).

``make_agent`` builds actor, critic, ``DDPGLoss`` (+ TD(0) value estimator with ``gamma``), ``SoftUpdate``
(tau), the annealed exploration module, both Adam optimisers and the learning-rate schedule;
``Agent.update`` does one gradient step of critic and actor on a sampled minibatch.

Options (``agent.*``, defaults = the plain DDPG above): ``feasible_actions`` (a projection onto the feasible set
at the actor's output; :meth:`Agent.on_collected` projects the executed actions before they enter the replay)
and ``actor_gradient=exact`` (the actor ascends the exact sum rate of the env's current channels, read from the
batch handed to :meth:`Agent.on_collected`, instead of the critic's Q).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, fields

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule
from torchrl.objectives import DDPGLoss, SoftUpdate

from ..envs import unwrap
from ..schema import Checks
from .config import check_agent, check_lr_decay
from .config import DDPGConfig as AgentConfig
from .config import MLPConfig as NetworkConfig
from .networks import FeasibleProjection, fit_whitening, make_actor, make_critic

LR_DECAY_MODES = ("per_step", "per_episode", "weight_decay", "inverse_time", "none")
ACTOR_GRADIENTS = ("critic", "exact")


def inverse_time_lr(mu0: float, decay: float, t: int, min_lr: float) -> float:
    """mu_t = mu_0 / (1 + lambda t), floored at ``min_lr`` (the decay argument of the Keras / TensorFlow
    optimisers of the paper's era)."""
    return max(min_lr, mu0 / (1.0 + decay * t))


class LRSchedule:
    """The paper's mu^(t) = lambda mu^(t-1), read as mu <- (1 - lambda) mu (see AgentConfig.lr_decay_mode), or
    ``inverse_time``: mu_t = mu_0 / (1 + lambda t) after t updates (mu_0 = each group's rate at construction)."""

    def __init__(self, optimizers: list[torch.optim.Optimizer], mode: str, decay: float, min_lr: float):
        if mode not in LR_DECAY_MODES:
            raise ValueError(f"agent.lr_decay_mode: expected one of {list(LR_DECAY_MODES)}, got {mode!r}")
        check_lr_decay(Checks({"agent": {"lr_decay_mode": mode, "lr_decay": decay}}), replay=True)
        self.optimizers, self.mode, self.factor, self.min_lr = optimizers, mode, 1.0 - decay, min_lr
        self.decay = decay
        self.initial = [[group["lr"] for group in opt.param_groups] for opt in optimizers]  # mu_0 per group
        self.t = 0  # updates seen (inverse_time)

    def _decay(self) -> None:
        for opt in self.optimizers:
            for group in opt.param_groups:
                group["lr"] = max(self.min_lr, group["lr"] * self.factor)

    def _inverse_time(self) -> None:
        for opt, lr0 in zip(self.optimizers, self.initial):
            for group, mu0 in zip(opt.param_groups, lr0):
                group["lr"] = inverse_time_lr(mu0, self.decay, self.t, self.min_lr)

    def after_update(self) -> None:
        self.t += 1
        if self.mode == "per_step":
            self._decay()
        elif self.mode == "inverse_time":
            self._inverse_time()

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
    projection: FeasibleProjection | None = None  # agent.feasible_actions (also inside the actor's output)
    env: object | None = field(default=None, repr=False)  # the env (actor_gradient=exact: its current channels)
    _current: TensorDictBase | None = field(default=None, init=False, repr=False)  # exact: see on_collected
    _last_actor_loss: torch.Tensor = field(default_factory=lambda: torch.tensor(float("nan")), init=False,
                                           repr=False)  # reported while the actor step is skipped
    _fast: "FastDDPG | None" = field(default=None, init=False, repr=False)  # see _fast_path
    _modules: list | None = field(default=None, init=False, repr=False)  # see train
    _act_plain: bool | None = field(default=None, init=False, repr=False)  # see act
    compile_backend: str = field(default="inductor", repr=False)  # agent.compile's torch.compile backend (tests)

    def train(self, mode: bool = True) -> None:
        """Batch norm in training mode for updates, running statistics while acting (the ``training`` flag of
        every submodule of actor and critic, as ``Module.train`` sets it, without its recursion twice a step)."""
        if self._modules is None:
            modules = [*self.actor.modules(), *self.critic.modules()]
            plain = all(type(m).train is torch.nn.Module.train for m in modules)
            self._modules = modules if plain else []
        if not self._modules:
            self.actor.train(mode)
            self.critic.train(mode)
            return
        for m in self._modules:
            m.training = mode

    def act(self, tensordict: TensorDictBase) -> TensorDictBase:
        """``policy(tensordict)`` (the actor's action plus the exploration noise, written into ``tensordict``)
        without the TensorDictSequential / TensorDictModule wrapping: for Gaussian noise the same calls on the
        same tensors (the actor's network, then the noise module's own ``_add_noise``: the same draw and the same
        clipping), at one env about a tenth of a step less; any other policy runs as it is."""
        if self._act_plain is None:
            self._act_plain = _plain_acting(self.policy, self.actor, self.exploration)
        if not self._act_plain:
            return self.policy(tensordict)
        action = self.actor.module(*[tensordict.get(k) for k in self.actor.in_keys])
        if exploration_type() in (ExplorationType.RANDOM, None):  # the module's own condition
            action = self.exploration._add_noise(action)
        tensordict.set(self.actor.out_keys[0], action)
        return tensordict

    def fit_whitening(self, observation: torch.Tensor) -> None:
        """Fit the input whitening of actor and critic on the first collected observations."""
        fit_whitening(self.actor, self.critic, observation)

    def on_collected(self, data: TensorDictBase) -> TensorDictBase:
        """The collected batch (one env step of the B envs, flat [B]) as the replay should store it.

        ``feasible_actions``: ``action`` is replaced by its projection onto the feasible set (the executed noisy
        action, as the env executes it). ``actor_gradient=exact``: keeps the observations of the env's current
        channels for the next actor steps: ``("next", "observation")`` of the envs that did not finish (the
        collector has already reset those that did, and their channels are new)."""
        if self.projection is not None:
            data = data.clone(False)
            with torch.no_grad():
                data.set("action", self.projection(data.get("action")))
        if self.cfg.actor_gradient == "exact":
            nxt = data.get("next")
            valid = ~nxt.get("done").reshape(-1)
            self._current = TensorDict({"observation": nxt.get("observation").detach(), "valid": valid},
                                       batch_size=data.batch_size)
        return data

    def actor_loss(self, batch: TensorDictBase) -> torch.Tensor | None:
        """The actor's loss: -Q(s, pi(s)) on ``batch`` (``actor_gradient=critic``) or -mean sum rate of pi(s) on
        the env's current channels (``exact``; None when no current observation is valid, e.g. at an episode
        end or before the first :meth:`on_collected`)."""
        if self.cfg.actor_gradient != "exact":
            return self.loss.loss_actor(batch)[0]
        from .exact import feasible_sum_rate  # noqa: PLC0415  (agents.exact is only needed for this option)

        current = self._current
        if current is None:
            return None
        valid = current.get("valid")
        if int(valid.sum()) < (2 if self._actor_has_batch_norm() else 1):
            return None
        action = self.actor(TensorDict({"observation": current.get("observation")},
                                       batch_size=current.batch_size)).get("action")
        rate = feasible_sum_rate(self.env, action)
        return -rate[valid].mean()

    def _actor_has_batch_norm(self) -> bool:
        return self.actor.training and any(isinstance(m, torch.nn.modules.batchnorm._BatchNorm)
                                           for m in self.actor.modules())

    def _descend(self, loss: torch.Tensor, optim: torch.optim.Optimizer, params, inputs=None) -> None:
        """One gradient step on ``loss`` (with optional gradient-norm clipping); ``inputs``: the only tensors
        whose gradients the backward pass computes (the fast path's actor step: not the critic's)."""
        optim.zero_grad(set_to_none=True)
        loss.backward(inputs=inputs)
        if self.cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(_trainable(params), self.cfg.grad_clip)
        optim.step()

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        cfg = self.cfg
        if cfg.reward_scale != 1.0:
            batch = batch.clone(False)
            batch.set(("next", "reward"), batch.get(("next", "reward")) * cfg.reward_scale)
        fast = self._fast_path()
        # Critic first, then the actor against the updated critic (torchrl sota-implementations/ddpg order).
        if fast is not None:
            loss_value = fast.loss_value(batch)
        else:
            loss_value, _ = self.loss.loss_value(batch)
        self._descend(loss_value, self.optim_critic, self.loss.value_network_params)
        if fast is not None and cfg.actor_gradient != "exact":
            loss_actor = fast.loss_actor(batch)
            inputs = fast.actor_params
        else:
            loss_actor, inputs = self.actor_loss(batch), None
        if loss_actor is not None:
            self._descend(loss_actor, self.optim_actor, self.loss.actor_network_params, inputs)
            self._last_actor_loss = loss_actor.detach()
        self.num_updates += 1
        if self.num_updates % max(1, cfg.target_update_interval) == 0:
            if fast is not None:
                fast.soft_update()
            else:
                self.target_updater.step()
        self.schedule.after_update()
        return {"loss_actor": self._last_actor_loss, "loss_value": loss_value.detach()}

    def _fast_path(self) -> "FastDDPG | None":
        """The plain-module twin of ``DDPGLoss`` (same tensors, same operations, same order: bit-identical
        losses, gradients and targets without TorchRL's per-call parameter swapping); None for other losses
        (TD3: its own TD3Loss path)."""
        if self._fast is None and FastDDPG.supports(self.loss):
            self._fast = FastDDPG(self.loss, self.target_updater)
            if self.cfg.compile:
                self._fast.compile(self.cfg.compile_mode, self.compile_backend)
        return self._fast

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
        self._fast = None  # the twins are rebuilt on the loaded tensors
        self.optim_actor.load_state_dict(state["optim_actor"])
        self.optim_critic.load_state_dict(state["optim_critic"])
        self.exploration.load_state_dict(state["exploration"])
        self.num_updates = int(state["num_updates"])
        self.schedule.t = self.num_updates  # one after_update() per update (inverse_time resumes at t)


class FastDDPG:
    """``DDPGLoss.loss_value`` / ``loss_actor`` and ``SoftUpdate.step`` on plain modules.

    The target networks are deep copies of actor and critic whose tensors *are* the loss's target parameters
    and buffers (``to_module`` once, not per call), so the soft update and the checkpoint see them; the
    actor's step back-propagates into the actor's parameters only (``inputs``), as TorchRL's detached critic
    parameters do. Same operations in the same order as TorchRL 0.15 (TD(0): r + gamma * (~terminated) * Q',
    l2 loss, mean; lerp_ with weight 1 - (1 - tau)): the results are bit-identical (tests/agents/test_ddpg_fast.py)."""

    def __init__(self, loss: DDPGLoss, updater: SoftUpdate):
        self.loss = loss
        self.actor, self.critic = loss.actor_network, loss.value_network
        self.actor_in = list(self.actor.in_keys)
        self.critic_in = list(self.critic.in_keys)
        self.action_key = self.actor.out_keys[0]
        self.value_key = self.critic.out_keys[0]
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        loss.target_actor_network_params.to_module(self.actor_target)  # shares the target tensors
        loss.target_value_network_params.to_module(self.critic_target)
        # the twins run in their source's mode, submodule by submodule (batch norm), as the swapped loss does
        self.mode_pairs = [*zip(self.actor_target.modules(), self.actor.modules()),
                           *zip(self.critic_target.modules(), self.critic.modules())]
        self.gamma = loss.value_estimator.gamma
        # gamma = 0 (our default: a contextual bandit): the TD target r + 0 * Q' is r for every finite Q', so the
        # target actor and critic forward passes (a quarter of an update's FLOPs) are skipped: every loss,
        # gradient and network is the same bit for bit. Two things nothing reads at gamma = 0 differ: the target
        # networks' batch-norm running statistics (those passes moved them) and a non-finite Q' (it made the
        # target NaN; the NaN guard's loss / gradient / parameter checks still stop a diverging run).
        self.bandit = float(self.gamma) == 0.0
        self.actor_params = [p for p in loss.actor_network_params.values(True, True) if p.requires_grad]
        if not updater.initialized:
            updater.init_()
        # what SoftUpdate moves: every trainable parameter of actor and critic towards its target twin (the
        # loss's public parameter sets; buffers such as batch-norm statistics are not soft-updated)
        self.sources, self.targets = [], []
        for name in ("actor_network", "value_network"):
            source, target = getattr(loss, f"{name}_params"), getattr(loss, f"target_{name}_params")
            for key, param in source.items(True, True):
                if param.requires_grad:
                    self.sources.append(param.data)
                    self.targets.append(target.get(key).data)
        self.weight = 1 - updater.eps
        self._value_core, self._actor_core = self._loss_value, self._loss_actor  # eager; see compile()

    @staticmethod
    def supports(loss) -> bool:
        """A DDPGLoss over one-output TensorDictModules (not sequences) whose critic reads the actor's action."""
        actor, critic = getattr(loss, "actor_network", None), getattr(loss, "value_network", None)
        plain = (lambda m: isinstance(m, TensorDictModule) and not isinstance(m, TensorDictSequential)
                 and len(m.out_keys) == 1)
        return (type(loss) is DDPGLoss and plain(actor) and plain(critic)
                and actor.out_keys[0] in critic.in_keys)

    def _q(self, module, args: list, action: torch.Tensor | None = None) -> torch.Tensor:
        """Q of ``module`` on the critic's inputs ``args`` (in ``critic_in`` order), ``action`` in the action's place."""
        if action is not None:
            args = [action if k == self.action_key else a for k, a in zip(self.critic_in, args)]
        return module.module(*args)

    def loss_value(self, batch: TensorDictBase) -> torch.Tensor:
        for twin, source in self.mode_pairs:
            twin.training = source.training
        nxt = batch.get("next")
        critic_args = [batch.get(k) for k in self.critic_in]
        if self.bandit:
            return self._value_core(critic_args, nxt.get("reward"))
        next_critic = [None if k == self.action_key else nxt.get(k) for k in self.critic_in]
        return self._value_core(critic_args, nxt.get("reward"), [nxt.get(k) for k in self.actor_in], next_critic,
                                nxt.get("terminated"))

    def _loss_value(self, critic_args: list, reward: torch.Tensor, next_actor: list | None = None,
                    next_critic: list | None = None, terminated: torch.Tensor | None = None) -> torch.Tensor:
        """The critic's loss on tensors (what :meth:`compile` compiles; the batch's keys are read outside)."""
        pred = self._q(self.critic, critic_args).squeeze(-1)
        if self.bandit:
            return torch.nn.functional.mse_loss(pred, reward.squeeze(-1).detach(), reduction="none").mean()
        with torch.no_grad():  # target parameters and replayed data: no graph either way
            next_action = self.actor_target.module(*next_actor)
            next_value = self._q(self.critic_target, next_critic, next_action)
            not_terminated = (~terminated).int()
            target = (reward + self.gamma * not_terminated * next_value).squeeze(-1)
        return torch.nn.functional.mse_loss(pred, target, reduction="none").mean()

    def loss_actor(self, batch: TensorDictBase) -> torch.Tensor:
        critic_args = [None if k == self.action_key else batch.get(k) for k in self.critic_in]
        return self._actor_core([batch.get(k) for k in self.actor_in], critic_args)

    def _loss_actor(self, actor_args: list, critic_args: list) -> torch.Tensor:
        action = self.actor.module(*actor_args)
        return (-self._q(self.critic, critic_args, action).squeeze(-1)).mean()

    def compile(self, mode: str | None = None, backend: str = "inductor") -> None:
        """``torch.compile`` both losses (forward and, through AOTAutograd, backward; the optimiser steps and the
        soft update stay eager), as torchrl's sota-implementations/ddpg compiles its update. Batch norm's
        train / eval switch is a guard: one graph per mode."""
        self._value_core = torch.compile(self._loss_value, mode=mode, backend=backend)
        self._actor_core = torch.compile(self._loss_actor, mode=mode, backend=backend)

    @torch.no_grad()
    def soft_update(self) -> None:
        torch._foreach_lerp_(self.targets, self.sources, self.weight)


def _plain_acting(policy, actor, exploration) -> bool:
    """Whether ``policy`` is exactly TensorDictSequential(actor, AdditiveGaussianModule) over a one-output actor
    without hooks, with the noise written back to the actor's output key (what :meth:`Agent.act` replays)."""
    modules = list(getattr(policy, "module", []))
    return (type(policy) is TensorDictSequential and len(modules) == 2 and modules[0] is actor
            and modules[1] is exploration and type(exploration) is AdditiveGaussianModule
            and type(actor) is TensorDictModule and len(actor.out_keys) == 1
            and exploration.action_key == actor.out_keys[0] and not actor._forward_hooks
            and not actor._forward_pre_hooks and not policy._forward_hooks and not policy._forward_pre_hooks)


def _trainable(params) -> list[torch.Tensor]:
    return [p for p in params.values(True, True) if p.requires_grad]


def validate_agent_config(cfg: AgentConfig) -> None:
    """The agent's ranges (:func:`ris_thz.agents.config.check_agent`, the rules the apps check) and its choices."""
    check_agent(Checks({"agent": {f.name: getattr(cfg, f.name) for f in fields(cfg)}}))
    if cfg.exploration not in ("gaussian", "ou"):
        raise ValueError(f"agent.exploration: expected gaussian or ou, got {cfg.exploration!r}")
    if cfg.actor_gradient not in ACTOR_GRADIENTS:
        raise ValueError(f"agent.actor_gradient: expected one of {list(ACTOR_GRADIENTS)}, got {cfg.actor_gradient!r}")


def feasible_projection(agent_cfg: AgentConfig, env) -> FeasibleProjection | None:
    """The actor-output projection of ``agent.feasible_actions=true`` for ``env`` (None when off)."""
    if not agent_cfg.feasible_actions:
        return None
    if env is None:
        raise ValueError("agent.feasible_actions=true: the agent needs the env (its action layout and sizes)")
    base = unwrap(env)
    if base.cfg.residual:
        raise ValueError("agent.feasible_actions=true needs env.residual=false: a residual action is a correction "
                         "of the previous action, not a point of the feasible set")
    return FeasibleProjection.for_env(base)


def _check_exact(agent_cfg: AgentConfig, env) -> None:
    if agent_cfg.actor_gradient == "exact" and env is None:
        raise ValueError("agent.actor_gradient=exact: the agent needs the training env (a TransformedEnv over "
                         "RISEnv) to evaluate the sum rate of its channels")


def exploration_spec(action_dim: int, net_cfg: NetworkConfig, device) -> Bounded:
    """The box the exploration noise is clipped to: the actor's reals live in [-1, 1] (tanh)."""
    bound = 1.0 if net_cfg.actor_output == "tanh" else 1e6
    return Bounded(-bound, bound, shape=(action_dim,), device=device)


def make_exploration(spec: Bounded, agent_cfg: AgentConfig, *, num_envs: int, device) -> torch.nn.Module:
    """The annealed exploration noise (Gaussian or Ornstein-Uhlenbeck) added to the actor's reals."""
    annealing_steps = max(1, agent_cfg.exploration_annealing_frames // max(1, num_envs))  # step() per env step
    if agent_cfg.exploration == "gaussian":
        return AdditiveGaussianModule(
            spec=spec, sigma_init=agent_cfg.exploration_sigma_init, sigma_end=agent_cfg.exploration_sigma_end,
            annealing_num_steps=annealing_steps, safe=True, device=device,
        )
    # Ornstein-Uhlenbeck: needs `is_init` from an InitTracker transform in the env
    return OrnsteinUhlenbeckProcessModule(
        spec=spec, eps_init=1.0, eps_end=agent_cfg.exploration_sigma_end / max(agent_cfg.exploration_sigma_init, 1e-12),
        annealing_num_steps=annealing_steps, sigma=agent_cfg.exploration_sigma_init, safe=True, device=device,
    )


@dataclass
class Parts:
    """What DDPG and TD3 share before their loss: actor (with the optional feasible projection), critic
    template, exploration and the acting policy."""

    projection: FeasibleProjection | None
    actor: TensorDictModule
    critic: TensorDictModule
    spec: Bounded  # the actor's box (exploration clipping; TD3's target policy smoothing)
    exploration: torch.nn.Module
    policy: TensorDictSequential


def make_parts(obs_dim: int, action_dim: int, agent_cfg: AgentConfig, net_cfg: NetworkConfig, *, num_envs: int,
               device: torch.device, env=None) -> Parts:
    """``env`` (the training env) is needed by ``agent.feasible_actions`` (layout, sizes) and
    ``agent.actor_gradient=exact`` (the sum rate of its current channels)."""
    projection = feasible_projection(agent_cfg, env)
    _check_exact(agent_cfg, env)
    actor = make_actor(obs_dim, action_dim, net_cfg, projection=projection).to(device)
    critic = make_critic(obs_dim, action_dim, net_cfg).to(device)
    # The actor's reals live in [-1, 1] (tanh): noise is added there and clipped back into that box; the env's
    # projection turns any reals into a feasible (F, Phi).
    spec = exploration_spec(action_dim, net_cfg, device)
    exploration = make_exploration(spec, agent_cfg, num_envs=num_envs, device=device)
    return Parts(projection, actor, critic, spec, exploration, TensorDictSequential(actor, exploration))


def assemble(cls: type[Agent], parts: Parts, loss, critic_params, agent_cfg: AgentConfig, env=None) -> Agent:
    """``cls`` around ``loss`` (DDPGLoss or TD3Loss): TD(0) value estimator with gamma, one SoftUpdate(tau),
    Adam for the actor and for ``critic_params``, the learning-rate schedule."""
    loss.make_value_estimator(gamma=agent_cfg.gamma)
    target_updater = SoftUpdate(loss, tau=agent_cfg.tau)
    wd = agent_cfg.lr_decay if agent_cfg.lr_decay_mode == "weight_decay" else 0.0
    kind = adam_options(agent_cfg)
    optim_actor = torch.optim.Adam(_trainable(loss.actor_network_params), lr=agent_cfg.actor_lr, weight_decay=wd,
                                   **kind)
    optim_critic = torch.optim.Adam(_trainable(critic_params), lr=agent_cfg.critic_lr, weight_decay=wd, **kind)
    schedule = LRSchedule([optim_actor, optim_critic], agent_cfg.lr_decay_mode, agent_cfg.lr_decay, agent_cfg.min_lr)
    return cls(parts.actor, parts.critic, parts.exploration, parts.policy, loss, target_updater, optim_actor,
               optim_critic, schedule, agent_cfg, projection=parts.projection, env=env)


ADAM_IMPLS = ("foreach", "single", "fused")


def adam_options(agent_cfg: AgentConfig) -> dict:
    """``agent.adam`` (default ``foreach``): torch's multi-tensor Adam -- bit-identical to the single-tensor
    loop (torch's CPU default) and ~1.3-2.5x faster on CPU; ``fused``: one kernel per tensor (~3-7x faster
    on CPU, not bit-identical: last-digit differences that grow over a run; opt-in)."""
    impl = getattr(agent_cfg, "adam", "foreach")
    if impl not in ADAM_IMPLS:
        raise ValueError(f"agent.adam: expected one of {list(ADAM_IMPLS)}, got {impl!r}")
    return {"foreach": {"foreach": True}, "single": {"foreach": False}, "fused": {"fused": True}}[impl]


def make_agent(obs_dim: int, action_dim: int, agent_cfg: AgentConfig, net_cfg: NetworkConfig,
               *, num_envs: int, device: torch.device, env=None) -> Agent:
    """Actor, critic, DDPGLoss, target updater, exploration, optimisers and LR schedule on ``device``."""
    validate_agent_config(agent_cfg)
    parts = make_parts(obs_dim, action_dim, agent_cfg, net_cfg, num_envs=num_envs, device=device, env=env)
    loss = DDPGLoss(parts.actor, parts.critic, loss_function="l2", delay_actor=True, delay_value=True)
    return assemble(Agent, parts, loss, loss.value_network_params, agent_cfg, env)
