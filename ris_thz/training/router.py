"""Training and serving the learned router (:mod:`ris_thz.agents.router`) on a RIS network scenario.

``python -m ris_thz.train scenario=paper_network`` trains ``agent=sumrate`` with ``network=router`` (the default
there: :func:`network_defaults`). The RL env (:class:`ris_thz.envs.RISEnv`) holds a chain's H, g, w and cannot
hold a network's link dicts, so the router trains from sampled channel batches instead: :class:`NetworkBatches`
draws ``num_envs`` fresh channels of the scenario per update (the training stream, seed ``seed``; the held-out
set has ``seed + budget.eval_seed_offset``), and :class:`RouterLearner` is the sumrate learner whose update
reads them. The loop is the sumrate trainer's own (:func:`ris_thz.training.sumrate.train_sumrate`: metrics,
checkpoints, max_seconds, divergence guard, resume of the channel stream).

Evaluation (:func:`ris_thz.evaluation.router.network_summary`): the router's held-out single action (one
forward pass per channel, no refinement) beside ``eval_schemes`` (default for a network: ``route``,
``fixed_chain``, ``wmmse_no_ris``) and random phases with the router's precoder, on the same held-out
channels; ratios to each.
"""

from __future__ import annotations


import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from ..agents.router import RouterConfig, RouterPolicy, as_router_config, router_sum_rate
from ..beamforming.base import normalise
from ..channel import Channels, make_generator, sample_channels, tx_power_w
from ..channel.config import as_scenario_config
from ..channel.network import check_network_distances
from ..evaluation.router import is_network
from .sumrate import SumRateLearner

Tensor = torch.Tensor

NETWORK_SCHEMES = ("route", "fixed_chain", "wmmse_no_ris")  # eval_schemes of a network run (the chain ones are refused)


def _typed_overrides() -> list[str]:
    """The command line's overrides under Hydra (empty outside it)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return [str(o) for o in HydraConfig.get().overrides.task]
    except (ImportError, ValueError):
        return []


def network_defaults(cfg: DictConfig) -> DictConfig:
    """The train config of a network scenario, before validation: ``agent=sumrate`` (the default) with
    ``network=router`` in place of the agent preset's chain network (``gnn``) unless ``network=`` was typed;
    ``eval_schemes`` the network's solvers unless typed. Refused (ValueError naming the key): another agent,
    ``network=`` a chain network (or ``network.<key>`` overrides without ``network=router``), ``mode=online``,
    ``users_range``, ``distance_range``; and ``network=router`` on a chain scenario. Returns ``cfg`` (changed in
    place) for a network, else ``cfg`` unchanged."""
    kind = str(OmegaConf.select(cfg, "network.kind", default="") or "")
    if not is_network(cfg):
        if kind == "router":
            raise ValueError("network: network=router needs a RIS network scenario (scenario=paper_network, "
                             "scenario.kind=network)")
        return cfg
    algorithm = str(OmegaConf.select(cfg, "agent.algorithm", default="") or "")
    if algorithm != "sumrate":
        raise ValueError(f"agent: scenario.kind=network trains agent=sumrate with network=router (the learned "
                         f"router); agent={cfg.agent.get('name', algorithm)} needs a RIS chain scenario")
    typed = {o.partition("=")[0].lstrip("+~") for o in _typed_overrides()}
    if kind != "router":
        loose = sorted(k for k in typed if k.startswith("network."))
        if loose and "network" not in typed:
            raise ValueError(f"network: {loose[0]} would set the chain policy's key; on scenario.kind=network pass "
                             "network=router with it (network=router network.<key>=...)")
        if "network" in typed:
            raise ValueError(f"network: scenario.kind=network takes network=router (the learned router), got "
                             f"network={cfg.network.get('name', kind)} (a chain policy)")
        with open_dict(cfg):
            cfg.network = OmegaConf.structured(RouterConfig())
    as_router_config(OmegaConf.to_container(cfg.network, resolve=True))
    if cfg.get("mode") != "heldout":
        raise ValueError(f"mode: scenario.kind=network trains mode=heldout (fresh channel batches), got {cfg.mode!r}")
    check_network_distances(cfg.scenario, "distance_range", cfg.get("distance_range"))  # the rule of the network
    for key in ("users_range", "distance_range"):  # what remains: the router trains at the scenario's K and layout
        if cfg.get(key) is not None:
            raise ValueError(f"{key}: must be null for the learned router (network=router trains at the scenario's "
                             f"users and layout), got {OmegaConf.to_container(cfg[key])!r}")
    if "eval_schemes" not in typed:
        with open_dict(cfg):
            cfg.eval_schemes = list(NETWORK_SCHEMES)
    with open_dict(cfg):
        cfg.budget.eval_polish_iters = 0  # the AO / rcg polish designs a chain
    return cfg


class NetworkBatches:
    """The router's training channels: ``batch_size`` fresh draws of the network scenario per :meth:`sample`,
    from one seeded generator (its state is the run's channel stream: ``run_state`` / ``load_run_state``, the
    env protocol of :mod:`ris_thz.training.resume`). ``batch_size`` is a torch.Size like an env's."""

    def __init__(self, cfg, batch_size: int, device):
        self.scenario = as_scenario_config(cfg.scenario)
        self.batch_size = torch.Size([int(batch_size)])
        self.device = torch.device(device)
        self.power = tx_power_w(self.scenario)
        self.generator = make_generator(int(cfg.seed), self.device)
        self.base_env = self
        self.norm_stats = None

    def set_seed(self, seed: int) -> None:
        self.generator.manual_seed(int(seed))

    def sample(self) -> Channels:
        return sample_channels(self.scenario, int(self.batch_size[0]), generator=self.generator, device=self.device)

    def run_state(self) -> dict:
        return {"generator": self.generator.get_state()}

    def load_run_state(self, state: dict) -> None:
        self.generator.set_state(state["generator"])


class RouterLearner(SumRateLearner):
    """:class:`~ris_thz.training.sumrate.SumRateLearner` for the router: each update draws a batch from the
    :class:`NetworkBatches` it is handed (where the sumrate learner resets its env) and steps Adam on
    -mean C (eq. sys_6) of the router's action on the exact network model."""

    def update(self, source: NetworkBatches) -> tuple[dict, Tensor, Tensor, list[Tensor]]:
        channels = source.sample()
        problem, _ = normalise(channels, source.power, None, make_generator(0, channels.device))
        self.actor.train()
        rate, F, phases, _ = router_sum_rate(self.actor, problem)
        loss = -rate.mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        params = [p for p in self.actor.parameters() if p.grad is not None]
        if self.cfg.grad_clip and self.cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(params, float(self.cfg.grad_clip))
        self.optimizer.step()
        self.num_updates += 1
        self.set_lrs([self.learning_rate(self.num_updates)])
        return {"loss_actor": loss.detach()}, rate.detach(), F.detach(), [t.detach() for t in phases]


def build_router(source, cfg, device) -> RouterLearner:
    """The router learner of a train config (``network=router``)."""
    net = as_router_config(OmegaConf.to_container(cfg.network, resolve=True))
    total = int(cfg.budget.episodes) * int(cfg.budget.episode_steps)
    return RouterLearner(RouterPolicy(net).to(device), OmegaConf.to_object(cfg.agent), total)


__all__ = ["NETWORK_SCHEMES", "NetworkBatches", "RouterLearner", "build_router", "network_defaults"]
