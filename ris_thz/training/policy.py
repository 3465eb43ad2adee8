"""A trained policy back from its checkpoint, run on any channel set (used by train, evaluate and figures)."""

from __future__ import annotations

import time

from pathlib import Path

import torch

from ..channel import Channels
from ..channel.wideband import realisations_of
from ..checkpoint import load_checkpoint
from ..config import structured_config
from ..envs import make_env
from ..evaluation import scheme_rows
from ..evaluation.policy import run_policy
from .registry import get_agent

Tensor = torch.Tensor


def policy_env(cfg, channels: Channels, *, steps: int, device, stats: dict | None,
               estimates: Channels | None = None):
    """An env serving ``channels`` (env b -> channel b) for ``steps`` policy steps, whitening like training, and
    returning every step's feasible action (``env.keep_state``). ``estimates``: the BS's estimate of each channel
    (imperfect CSI: the policy reads it, the rate is the truth's); None = perfect CSI, whatever CSI the policy
    was trained under (the evaluation, not the checkpoint, says what the BS knows). ``agent.eval_precoder``
    (sumrate) replaces ``env.phases_precoder``: F for the policy's phases at evaluation."""
    cfg.env.episode_steps = max(int(cfg.env.episode_steps), int(steps))  # one episode covers the whole run
    cfg.env.keep_state = True
    if cfg.agent.get("eval_precoder"):  # the sumrate learner is served with its (stronger) evaluation precoder
        cfg.env.phases_precoder = str(cfg.agent.eval_precoder)
    if "csi" in cfg:
        cfg.csi.nmse = 0.0  # the env draws no estimate of its own: ``estimates`` is the evaluation's
    if any_users(cfg) and channels.num_users != int(cfg.scenario.users):
        at_users(cfg, channels.num_users)
        stats = None
    return make_env(cfg, batch_size=realisations_of(channels), device=device, channels=channels.to(device), stats=stats,
                    estimates=None if estimates is None else estimates.to(device))


def policy_steps(cfg) -> int:
    """Policy steps per held-out channel: ``budget.eval_refine_steps``, except 1 for the critic-free learner
    (deterministic and blind to its previous action: every further step repeats the first)."""
    return 1 if str(cfg.agent.get("algorithm", "")) == "sumrate" else int(cfg.budget.eval_refine_steps)


def at_users(cfg, users: int) -> None:
    """``cfg`` (in place) for an env of the GNN policy at another K: the GNN reads the raw channels, so the flat
    observation (whose whitening statistics have the training K's size) is served unwhitened."""
    cfg.scenario.users, cfg.env.normalization = int(users), "none"


def any_users(cfg) -> bool:
    """Whether the run's policy runs at any number of users K (``network=gnn`` with ``arch=gnn``)."""
    net = cfg.get("network", {}) or {}
    return net.get("kind") == "router" or (net.get("kind") == "gnn" and net.get("arch", "gnn") == "gnn")


SIZE_KEYS = (("hop", "num_hops"), ("users", "users"), ("antennas", "antennas"), ("ris_elements", "ris_elements"))
"""(short key, scenario field) of each size a policy's networks are built for: I, K, M, N_i."""


def policy_sizes(scenario) -> dict:
    """{scenario field: value} of :data:`SIZE_KEYS` from a scenario mapping (a config or checkpoint dict);
    KeyError / TypeError / ValueError when one is missing or not an integer. A RIS network
    (``kind=network``) has hop 0: the learned router runs at any number of RISs R."""
    if scenario.get("kind") == "network":
        return {name: 0 if name == "num_hops" else int(scenario[name]) for _, name in SIZE_KEYS}
    return {name: int(scenario[name]) for _, name in SIZE_KEYS}


def channel_sizes(channels: Channels) -> dict:
    """{scenario field: value} of :data:`SIZE_KEYS` of a channel set (N_i: one number when every RIS has it)."""
    ris = list(channels.ris_elements)
    return {"num_hops": 0 if channels.network is not None else channels.num_hops, "users": channels.num_users,
            "antennas": channels.num_antennas,
            "ris_elements": ris[0] if len(set(ris)) == 1 else ris}


def check_policy_sizes(trained: dict, given: dict, *, any_k: bool, key: str, where: str) -> None:
    """The sizes a policy was trained for (``trained``) against those it is given (both :func:`policy_sizes`
    dicts); ``any_k``: K is not compared (the GNN shares its weights across users). ValueError
    ``<key>: the policy was trained for hop=2, this <where> has hop=1; pass hop=2``."""
    mismatch = [(short, trained[name], given[name]) for short, name in SIZE_KEYS
                if not (any_k and name == "users") and trained[name] != given[name]]
    if mismatch:
        got = ", ".join(f"{k}={b}" for k, _, b in mismatch)
        want = " ".join(f"{k}={a}" for k, a, _ in mismatch)
        raise ValueError(f"{key}: the policy was trained for {want.replace(' ', ', ')}, this {where} has "
                         f"{got}; pass {want}")


def serve_policy(cfg, channels: Channels, *, steps: int | None, device, stats: dict | None,
                 estimates: Channels | None = None):
    """(env on ``channels``, steps) for the policy of the run config ``cfg`` (changed in place by
    :func:`policy_env`): ``steps`` None -> :func:`policy_steps`; the channels' sizes checked against the run's."""
    steps = int(policy_steps(cfg) if steps is None else steps)
    if steps < 1:
        raise ValueError(f"refine_steps: must be >= 1, got {steps}")
    check_policy_sizes(policy_sizes(cfg.scenario), channel_sizes(channels), any_k=any_users(cfg), key="channels",
                       where="channel set")
    return policy_env(cfg, channels, steps=steps, device=device, stats=stats, estimates=estimates), steps


def load_policy(checkpoint_path_or_run_dir: str | Path, channels: Channels, *, steps: int | None = None, device,
                estimates: Channels | None = None):
    """(actor, resolved config, env on ``channels``, steps) from a checkpoint or run dir; the actor is rebuilt by
    the registered builder of the run's ``agent.algorithm``. ``steps`` None -> ``budget.eval_refine_steps``."""
    state = load_checkpoint(checkpoint_path_or_run_dir, map_location=device)
    cfg = structured_config(state["config"])
    env, steps = serve_policy(cfg, channels, steps=steps, device=device, stats=state.get("norm_stats"),
                              estimates=estimates)
    learner = get_agent(cfg.agent.algorithm).build(env, cfg, torch.device(device))
    learner.load_state_dict(state["agent"])
    learner.train(False)
    return learner.actor, cfg, env, steps


def evaluate_policy(checkpoint_path_or_run_dir: str | Path, channels: Channels, *, refine_steps: int | None = None,
                    device: torch.device | str | None = None, noise_sigma: float | None = None,
                    estimates: Channels | None = None, timing: dict | None = None
                    ) -> tuple[Tensor, Tensor, list[Tensor]]:
    """Best feasible action of the trained policy on every channel of ``channels``.

    Args:
        checkpoint_path_or_run_dir: a training run dir (its ``checkpoint.pt``) or a checkpoint file.
        channels: [B] channel realisations (same sizes M, K, N_i as the training scenario).
        refine_steps: policy steps per channel from the initial action; None -> the run's
            ``budget.eval_refine_steps``.
        device: where to run; None -> the channels' device.
        noise_sigma: Gaussian noise on the actor's reals at every step; None -> the run's
            ``agent.eval_noise_sigma`` (0 when the agent has none); 0 with ``refine_steps=1`` is the
            deterministic policy's single action.
        estimates: imperfect CSI, the BS's estimate of ``channels`` (:func:`ris_thz.channel.csi.estimate_for`):
            the policy's input; the rates are scored on ``channels``. None: perfect CSI.

        timing: a dict to fill with ``load_ms`` (checkpoint load, env and network build: once per policy) and
            ``inference_ms_per_channel`` (the policy's steps on the batch -- forward passes, the env's precoder
            and reward -- per channel: what the policy costs in use).

    Returns:
        (sum_rate [B] float64 on CPU, F [B, M, K] complex, phases: I tensors [B, N_i] complex).
    """
    device = torch.device(device) if device is not None else channels.device
    if channels.network is not None:  # a RIS network: the learned router's single action (training.router)
        from ..evaluation.router import router_checkpoint_action

        return router_checkpoint_action(checkpoint_path_or_run_dir, channels, device=device, timing=timing)
    t0 = time.perf_counter()
    actor, cfg, env, steps = load_policy(checkpoint_path_or_run_dir, channels, steps=refine_steps, device=device,
                                         estimates=estimates)
    return _run_actor(actor, cfg, env, steps, noise_sigma, device, timing, t0)


def evaluate_learner(learner, cfg, channels: Channels, *, norm_stats: dict | None, refine_steps: int | None = None,
                     device: torch.device | str | None = None, noise_sigma: float | None = None,
                     estimates: Channels | None = None, timing: dict | None = None
                     ) -> tuple[Tensor, Tensor, list[Tensor]]:
    """:func:`evaluate_policy` of a learner this process holds (a run that has just trained it): ``cfg`` its
    run config (copied, not changed), ``norm_stats`` its training env's whitening statistics; the same env,
    steps and noise as from its checkpoint, without reading the checkpoint or rebuilding the networks
    (``load_ms``: the env build)."""
    from omegaconf import OmegaConf

    device = torch.device(device) if device is not None else channels.device
    t0 = time.perf_counter()
    cfg = structured_config(OmegaConf.to_container(cfg, resolve=True))  # what the checkpoint holds
    env, steps = serve_policy(cfg, channels, steps=refine_steps, device=device, stats=norm_stats,
                              estimates=estimates)
    learner.train(False)
    return _run_actor(learner.actor, cfg, env, steps, noise_sigma, device, timing, t0)


def _run_actor(actor, cfg, env, steps: int, noise_sigma: float | None, device, timing: dict | None, t0: float
               ) -> tuple[Tensor, Tensor, list[Tensor]]:
    """The best of ``steps`` actions of ``actor`` on ``env`` (noise from the run's seed + 1); fills ``timing``."""
    sigma = float(cfg.agent.get("eval_noise_sigma", 0.0)) if noise_sigma is None else float(noise_sigma)
    gen = torch.Generator(device=device)
    gen.manual_seed(int(cfg.seed) + 1)
    _synchronize(device)
    t1 = time.perf_counter()
    best = run_policy(env, actor, steps, noise_sigma=sigma, generator=gen)
    _synchronize(device)
    if timing is not None:
        timing["load_ms"] = 1e3 * (t1 - t0)
        timing["inference_ms_per_channel"] = 1e3 * (time.perf_counter() - t1) / max(1, int(env.batch_size[0]))
    return best.sum_rate.cpu(), best.F, best.phases


def policy_rows(checkpoint: str | Path, channels: Channels, *, label: str, bandwidth_hz: float, distance_m: float,
                refine_steps: int | None = None, noise_sigma: float | None = None, estimates: Channels | None = None,
                csi=None, load_ms: list[float] | None = None) -> list[dict]:
    """results.csv rows (scheme ``label``) of the trained policy in ``checkpoint`` (a training run dir or .pt
    file) on ``channels`` (:func:`evaluate_policy` with ``refine_steps`` / ``noise_sigma``; ``estimates``:
    imperfect CSI, the policy's input, rates scored on ``channels``; ``csi`` its setting, named in the rows).
    ``solve_time_ms`` is the policy's inference per channel; its checkpoint load and env build (once per
    policy) are appended to ``load_ms``, reported apart and not counted as the policy's cost."""
    timing: dict = {}
    rate = evaluate_policy(checkpoint, channels, refine_steps=refine_steps, device=channels.device,
                           noise_sigma=noise_sigma, estimates=estimates, timing=timing)[0]
    if load_ms is not None:
        load_ms.append(timing["load_ms"])
    return scheme_rows(label, rate, bandwidth_hz=bandwidth_hz, solve_time_ms=timing["inference_ms_per_channel"],
                       distance_m=distance_m, csi=csi)


def _synchronize(device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)
