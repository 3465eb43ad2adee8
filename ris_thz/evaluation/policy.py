"""Running a policy in the environment (paper Section IV.C, Algorithm 1).

For every channel the environment starts from the initial action a^(0) (``env.init``), the policy acts for
``steps`` steps (each step sees the previous feasible action in its state), and :class:`BestTracker` keeps the
best feasible action reached. ``steps=1`` without noise is the policy's *single action*: one forward pass, no
search -- the number that says whether a channel -> beamformer mapping was learned.

Imperfect CSI lives in the env (:class:`ris_thz.envs.RISEnv` with ``csi=`` or a pool's ``estimates``): the policy
reads the estimate in the observation, and the tracked ``sum_rate`` is the env's, i.e. the true channels' rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

Tensor = torch.Tensor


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
        """:meth:`keep` the feasible actions of an env step's output (``prev_action`` is there with
        env.keep_state=true, as in evaluation envs; otherwise only the rates are tracked)."""
        prev = next_td.get("prev_action", None)
        if prev is None:
            self.keep(next_td.get("sum_rate"))
            return
        hops = sum(1 for k in prev.keys() if str(k).startswith("theta_"))
        self.keep(next_td.get("sum_rate"), torch.view_as_complex(prev.get("F").contiguous()),
                  [torch.view_as_complex(prev.get(f"theta_{i + 1}").contiguous()) for i in range(hops)])

    @torch.no_grad()
    def keep(self, rate: Tensor, F: Tensor | None = None, phases: list[Tensor] | None = None) -> None:
        """Per env, keep (rate, F [B, M, K], phases) where ``rate`` [B] beats the best so far (strictly); a
        wideband F may carry a subcarrier axis, [B, S, M, K] (the observed or all subcarriers' precoders)."""
        rate = rate.reshape(-1).to(torch.float64)
        better = rate > self.sum_rate
        if not bool(better.any()):
            return
        self.sum_rate = torch.where(better, rate, self.sum_rate)
        if F is None:
            return
        if self.F is None:
            self.F, self.phases = F.clone(), [p.clone() for p in phases]
            return
        self.F = torch.where(better.view(-1, *([1] * (F.ndim - 1))), F, self.F)
        self.phases = [torch.where(better.view(-1, 1), p, q) for p, q in zip(phases, self.phases)]

    def state_dict(self) -> dict:
        return {"sum_rate": self.sum_rate, "F": self.F, "phases": self.phases}

    @classmethod
    def from_state(cls, state: dict) -> "BestTracker":
        return cls(state["sum_rate"], state["F"], state["phases"])


@torch.no_grad()
def run_policy(env, actor, steps: int, *, noise_sigma: float = 0.0, generator: torch.Generator | None = None
               ) -> BestTracker:
    """Run ``actor`` from the env's initial action for ``steps`` steps; return the best feasible actions.

    The actor acts deterministically (eval mode); ``noise_sigma`` > 0 adds Gaussian noise to its reals
    (clipped to [-1, 1]) from ``generator``."""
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
