"""A trained policy back from its checkpoint, run on any channel set (used by train, evaluate and figures)."""

from __future__ import annotations

from pathlib import Path

import torch

from ..channel import Channels
from ..channel.wideband import realisations_of
from ..checkpoint import load_checkpoint
from ..config import structured_config
from ..envs import make_env
from ..evaluation.policy import run_policy
from .registry import get_agent

Tensor = torch.Tensor


def policy_env(cfg, channels: Channels, *, steps: int, device, stats: dict | None,
               estimates: Channels | None = None):
    """An env serving ``channels`` (env b -> channel b) for ``steps`` policy steps, whitening like training, and
    returning every step's feasible action (``env.keep_state``). ``estimates``: the BS's estimate of each channel
    (imperfect CSI: the policy reads it, the rate is the truth's); None = perfect CSI, whatever CSI the policy
    was trained under (the evaluation, not the checkpoint, says what the BS knows)."""
    cfg.env.episode_steps = max(int(cfg.env.episode_steps), int(steps))  # one episode covers the whole run
    cfg.env.keep_state = True
    if "csi" in cfg:
        cfg.csi.nmse = 0.0  # the env draws no estimate of its own: ``estimates`` is the evaluation's
    return make_env(cfg, batch_size=realisations_of(channels), device=device, channels=channels.to(device), stats=stats,
                    estimates=None if estimates is None else estimates.to(device))


def load_policy(checkpoint_path_or_run_dir: str | Path, channels: Channels, *, steps: int | None = None, device,
                estimates: Channels | None = None):
    """(actor, resolved config, env on ``channels``, steps) from a checkpoint or run dir; the actor is rebuilt by
    the registered builder of the run's ``agent.algorithm``. ``steps`` None -> ``budget.eval_refine_steps``."""
    state = load_checkpoint(checkpoint_path_or_run_dir, map_location=device)
    cfg = structured_config(state["config"])
    steps = int(cfg.budget.eval_refine_steps if steps is None else steps)
    if steps < 1:
        raise ValueError(f"refine_steps: must be >= 1, got {steps}")
    sc = cfg.scenario
    trained = (int(sc.antennas), int(sc.users), int(sc.num_hops), [int(sc.ris_elements)] * int(sc.num_hops))
    given = (channels.num_antennas, channels.num_users, channels.num_hops, list(channels.ris_elements))
    if trained != given:
        raise ValueError(f"channels: the policy was trained for antennas M={trained[0]}, users K={trained[1]}, "
                         f"hop I={trained[2]}, ris_elements N_i={trained[3]}; got M={given[0]}, K={given[1]}, "
                         f"I={given[2]}, N_i={given[3]} (pass the training run's hop / users / antennas / "
                         "ris_elements)")
    env = policy_env(cfg, channels, steps=steps, device=device, stats=state.get("norm_stats"), estimates=estimates)
    learner = get_agent(cfg.agent.algorithm).build(env, cfg, torch.device(device))
    learner.load_state_dict(state["agent"])
    learner.train(False)
    return learner.actor, cfg, env, steps


def evaluate_policy(checkpoint_path_or_run_dir: str | Path, channels: Channels, *, refine_steps: int | None = None,
                    device: torch.device | str | None = None, noise_sigma: float | None = None,
                    estimates: Channels | None = None) -> tuple[Tensor, Tensor, list[Tensor]]:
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

    Returns:
        (sum_rate [B] float64 on CPU, F [B, M, K] complex, phases: I tensors [B, N_i] complex).
    """
    device = torch.device(device) if device is not None else channels.device
    actor, cfg, env, steps = load_policy(checkpoint_path_or_run_dir, channels, steps=refine_steps, device=device,
                                         estimates=estimates)
    sigma = float(cfg.agent.get("eval_noise_sigma", 0.0)) if noise_sigma is None else float(noise_sigma)
    gen = torch.Generator(device=device)
    gen.manual_seed(int(cfg.seed) + 1)
    best = run_policy(env, actor, steps, noise_sigma=sigma, generator=gen)
    return best.sum_rate.cpu(), best.F, best.phases
