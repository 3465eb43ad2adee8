"""Running a trained policy: held-out evaluation and the ``ddpg`` scheme of ``ris_thz.evaluate``.

Evaluation follows the paper (Section IV.C, Algorithm 1): for every channel the environment starts from the
initial action a^(0) (``env.init``), the deterministic actor acts for ``refine_steps`` steps (each step sees the
previous feasible action in its state), and the result is the best feasible action reached, i.e. the largest
sum rate over those steps. The initial action itself does not count unless the actor reproduces it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from ..channel import Channels

Tensor = torch.Tensor


def build_env(cfg: DictConfig, *, batch_size: int, device: torch.device, channels: Channels | None = None,
              stats: dict | None = None):
    """``ris_thz.envs.make_env`` on fresh scenario draws, or serving the fixed ``channels`` (env b -> channel b).

    ``stats``: the training env's observation normalisation (so an evaluation env whitens exactly alike)."""
    from ..envs import make_env

    return make_env(cfg, batch_size=batch_size, device=device, channels=channels, stats=stats)


@dataclass
class BestTracker:
    """Per-env best feasible action seen so far (sum rate, F, theta_i)."""

    sum_rate: Tensor
    F: Tensor | None = None
    phases: list[Tensor] | None = None

    @classmethod
    def empty(cls, batch: int, device) -> "BestTracker":
        return cls(torch.full((batch,), float("-inf"), dtype=torch.float64, device=device))

    @torch.no_grad()
    def update(self, next_td: TensorDictBase) -> None:
        rate = next_td.get("sum_rate").reshape(-1).to(torch.float64)
        better = rate > self.sum_rate
        if not bool(better.any()):
            return
        self.sum_rate = torch.where(better, rate, self.sum_rate)
        prev = next_td.get("prev_action", None)  # present with env.keep_state=true (evaluation envs)
        if prev is None:
            return
        F = torch.view_as_complex(prev.get("F").contiguous())
        phases = [torch.view_as_complex(prev.get(f"theta_{i + 1}").contiguous())
                  for i in range(len([k for k in prev.keys() if str(k).startswith("theta_")]))]
        if self.F is None:
            self.F, self.phases = F.clone(), [p.clone() for p in phases]
            return
        self.F = torch.where(better.view(-1, 1, 1), F, self.F)
        self.phases = [torch.where(better.view(-1, 1), p, q) for p, q in zip(phases, self.phases)]

    def state_dict(self) -> dict:
        return {"sum_rate": self.sum_rate, "F": self.F, "phases": self.phases}

    @classmethod
    def from_state(cls, state: dict) -> "BestTracker":
        return cls(state["sum_rate"], state["F"], state["phases"])


@torch.no_grad()
def refine(env, actor, steps: int, *, noise_sigma: float = 0.0, generator: torch.Generator | None = None
           ) -> BestTracker:
    """Run ``actor`` from the env's initial action for ``steps`` steps; track the best feasible action."""
    was_training = actor.training
    actor.eval()
    try:
        td = env.reset()
        best = BestTracker.empty(env.batch_size[0], td.device)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            for _ in range(int(steps)):
                td = actor(td)
                if noise_sigma > 0:
                    a = td.get("action")
                    noise = torch.randn(a.shape, generator=generator, device=a.device, dtype=a.dtype)
                    td.set("action", (a + noise_sigma * noise).clamp(-1.0, 1.0))
                td = env.step(td)
                best.update(td.get("next"))
                td = step_mdp(td)
    finally:
        actor.train(was_training)
    return best


def load_policy(checkpoint_path_or_run_dir: str | Path, device: torch.device | str = "cpu"):
    """(actor, resolved config, the training env's observation stats) from a checkpoint or run dir."""
    from ..checkpoint import load_checkpoint
    from .ddpg import make_agent

    state = load_checkpoint(checkpoint_path_or_run_dir, map_location=device)
    from ..train import structured_config

    cfg = structured_config(state["config"])
    agent = make_agent(state["obs_dim"], state["action_dim"], OmegaConf.to_object(cfg.agent),
                       OmegaConf.to_object(cfg.network), num_envs=int(cfg.num_envs), device=torch.device(device))
    agent.load_state_dict(state["agent"])
    agent.train(False)
    return agent.actor, cfg, state.get("norm_stats")


def evaluate_policy(checkpoint_path_or_run_dir: str | Path, channels: Channels, *, refine_steps: int | None = None,
                    device: torch.device | str | None = None, noise_sigma: float | None = None
                    ) -> tuple[Tensor, Tensor, list[Tensor]]:
    """Best feasible action of the trained policy on every channel of ``channels``.

    Args:
        checkpoint_path_or_run_dir: a training run dir (its ``checkpoint.pt``) or a checkpoint file.
        channels: [B] channel realisations (same sizes M, K, N_i as the training scenario).
        refine_steps: policy steps per channel from the initial action; None -> the run's
            ``budget.eval_refine_steps``.
        device: where to run; None -> the channels' device.
        noise_sigma: Gaussian noise on the actor's reals at every refinement step; None -> the run's
            ``agent.eval_noise_sigma``; 0 with ``refine_steps=1`` is the deterministic policy's single action.

    Returns:
        (sum_rate [B] float64 on CPU, F [B, M, K] complex, phases: I tensors [B, N_i] complex).
    """
    device = torch.device(device) if device is not None else channels.device
    actor, cfg, stats = load_policy(checkpoint_path_or_run_dir, device)
    sizes = (cfg.scenario.antennas, cfg.scenario.users)
    if (channels.num_antennas, channels.num_users) != tuple(sizes):
        raise ValueError(f"channels: the policy was trained for antennas M={sizes[0]}, users K={sizes[1]}; "
                         f"got M={channels.num_antennas}, K={channels.num_users}")
    steps = int(cfg.budget.eval_refine_steps if refine_steps is None else refine_steps)
    if steps < 1:
        raise ValueError(f"refine_steps: must be >= 1, got {steps}")
    cfg.env.episode_steps = max(int(cfg.env.episode_steps), steps)  # one episode covers the whole refinement
    cfg.env.keep_state = True  # the feasible action of each step ("prev_action") is returned
    env = build_env(cfg, batch_size=channels.batch_size, device=device, channels=channels.to(device),
                    stats=stats)
    sigma = float(cfg.agent.get("eval_noise_sigma", 0.0) or 0.0) if noise_sigma is None else float(noise_sigma)
    gen = torch.Generator(device=device)
    gen.manual_seed(int(cfg.seed) + 1)
    best = refine(env, actor, steps, noise_sigma=sigma, generator=gen)
    return best.sum_rate.cpu(), best.F, best.phases


@torch.no_grad()
def random_search(channels: Channels, tries: int, *, power: float, generator: torch.Generator | None = None,
                  chunk: int = 64) -> Tensor:
    """Reference for DDPG's best-of-T result: best sum rate over ``tries`` uniform random phase draws, each with
    the closed-form precoder of phases mode (ZF + water-filling if K <= M, else RZF). [B] float64 on CPU.

    DDPG's evaluation keeps the best of T feasible actions, so it must beat this at the same T to show that
    the policy learned something beyond drawing many candidates."""
    from ..beamforming.linear import rzf, zf_water_filling
    from ..system import cascaded_channel, random_phases, sum_rate

    B, K, M = channels.batch_size, channels.num_users, channels.num_antennas
    noise = channels.noise_tensor()
    best = torch.full((B,), float("-inf"), dtype=torch.float64, device=channels.device)
    for start in range(0, int(tries), chunk):
        n = min(chunk, int(tries) - start)
        rep = Channels([h.repeat_interleave(n, 0) for h in channels.H], channels.g.repeat_interleave(n, 0),
                       channels.w.repeat_interleave(n, 0), noise.repeat_interleave(n, 0))
        phases = random_phases(B * n, channels.ris_elements, generator=generator, device=channels.device,
                               dtype=channels.dtype)
        h = cascaded_channel(rep.H, rep.g, rep.w, phases)
        F = zf_water_filling(h, power, rep.noise_tensor()) if K <= M else rzf(h, power, rep.noise_tensor())
        rate = sum_rate(h, F, rep.noise_tensor()).to(torch.float64).view(B, n).max(-1).values
        best = torch.maximum(best, rate)
    return best.cpu()
