"""TD3 (Fujimoto, van Hoof, Meger, ICML 2018) assembled from TorchRL pieces, with DDPG's interface.

``make_td3_agent`` builds the actor (and exploration) exactly as DDPG does, twin critics from the same
:class:`~ris_thz.agents.networks.Critic` (TorchRL ``TD3Loss`` stacks ``num_qvalue_nets`` independently initialised
copies of it, trained in one vmapped call), target policy smoothing (``policy_noise`` clipped at ``noise_clip``, in
the actor's [-1, 1] reals), the TD(0) value estimator with ``gamma`` and one ``SoftUpdate(tau)`` over actor and
critics. :class:`TD3Agent` has :class:`~ris_thz.agents.ddpg.Agent`'s interface (so the DDPG loop
:func:`ris_thz.training.ddpg.train_ddpg` drives it unchanged); its :meth:`TD3Agent.update` does a critic step
at every call and the actor step plus the target soft update every ``policy_delay`` calls (the delay lives in
the learner, not in the loss: ``TD3Loss`` computes both losses whenever asked).

The options of DDPG carry over: ``feasible_actions`` (projection at the actor's output, projected replay) and
``actor_gradient=exact`` (the delayed actor step ascends the exact sum rate instead of Q_1).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.objectives import TD3Loss

from .config import MLPConfig as NetworkConfig
from .config import TD3Config
from .ddpg import Agent, assemble, make_parts, validate_agent_config
from .networks import fit_whitening

WHITEN_KEYS = ("loc", "scale", "fitted")


def validate_td3_config(cfg: TD3Config) -> None:
    validate_agent_config(cfg)
    checks = [
        (cfg.num_qvalue_nets >= 1, "agent.num_qvalue_nets: must be >= 1"),
        (cfg.policy_delay >= 1, "agent.policy_delay: must be >= 1"),
        (cfg.policy_noise >= 0 and cfg.noise_clip >= 0, "agent.policy_noise / agent.noise_clip: must be >= 0"),
    ]
    for ok, msg in checks:
        if not ok:
            raise ValueError(msg)


@dataclass
class TD3Agent(Agent):
    """DDPG's :class:`Agent` with ``loss`` a ``TD3Loss`` (twin critics) and delayed actor / target updates.

    ``critic`` is the template module; the trained critics are the loss's stacked ``qvalue_network_params``
    (``loss.state_dict()`` holds them, so checkpoints do)."""

    def fit_whitening(self, observation: torch.Tensor) -> None:
        """Fit the actor's and the critic template's whitening, then copy the statistics into every stacked
        critic and every target copy (TD3Loss holds its own tensors for them, unlike DDPGLoss's live critic)."""
        fit_whitening(self.actor, self.critic, observation)
        with torch.no_grad():
            pairs = [("qvalue_network_params", self.critic.module.obs_whiten),
                     ("target_qvalue_network_params", self.critic.module.obs_whiten),
                     ("target_actor_network_params", self.actor.module.whiten)]
            for attr, whiten in pairs:
                params = getattr(self.loss, attr, None)
                if whiten is None or params is None:
                    continue
                prefix = ("module", "obs_whiten") if whiten is self.critic.module.obs_whiten else ("module", "whiten")
                for key in WHITEN_KEYS:
                    dst = params.get((*prefix, key))
                    dst.data.copy_(getattr(whiten, key).expand_as(dst))

    def update(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        if cfg.reward_scale != 1.0:
            batch = batch.clone(False)
            batch.set(("next", "reward"), batch.get(("next", "reward")) * cfg.reward_scale)
        loss_value, _ = self.loss.value_loss(batch)  # sum over the twin critics of the l2 TD(0) errors
        self._descend(loss_value, self.optim_critic, self.loss.qvalue_network_params)
        self.num_updates += 1
        if self.num_updates % max(1, int(cfg.policy_delay)) == 0:
            loss_actor = self.actor_loss(batch)
            if loss_actor is not None:
                self._descend(loss_actor, self.optim_actor, self.loss.actor_network_params)
                self._last_actor_loss = loss_actor.detach()
            self.target_updater.step()
        self.schedule.after_update()
        return {"loss_actor": self._last_actor_loss, "loss_value": loss_value.detach()}

    def actor_loss(self, batch: TensorDictBase) -> torch.Tensor | None:
        """-Q_1(s, pi(s)) on ``batch`` (TD3Loss.actor_loss), or the exact sum-rate loss (see Agent.actor_loss)."""
        if self.cfg.actor_gradient != "exact":
            return self.loss.actor_loss(batch)[0]
        return super().actor_loss(batch)


def make_td3_agent(obs_dim: int, action_dim: int, agent_cfg: TD3Config, net_cfg: NetworkConfig,
                   *, num_envs: int, device: torch.device, env=None) -> TD3Agent:
    """Actor, twin critics, TD3Loss, target updater, exploration, optimisers and LR schedule on ``device``."""
    validate_td3_config(agent_cfg)
    parts = make_parts(obs_dim, action_dim, agent_cfg, net_cfg, num_envs=num_envs, device=device, env=env)
    loss = TD3Loss(parts.actor, parts.critic, action_spec=parts.spec, num_qvalue_nets=int(agent_cfg.num_qvalue_nets),
                   policy_noise=float(agent_cfg.policy_noise), noise_clip=float(agent_cfg.noise_clip),
                   loss_function="l2", delay_actor=True, delay_qvalue=True)
    return assemble(TD3Agent, parts, loss, loss.qvalue_network_params, agent_cfg, env)
