"""Critic-free training on the exact, differentiable sum rate (no replay, no exploration, no value function).

The beamforming problem is a one-step contextual bandit whose reward is a known, differentiable function of
the action: C(a; channel) = sum_k log2(1 + rho_k) of the env's feasible action (eq. sys_6). A policy can
therefore be trained by plain gradient ascent on E_channel[C(pi(channel); channel)] (Jiang, Cheng, Yu, JSAC
2021; PODS, Zamora et al. 2021) with fresh channels in every batch. This module holds

* :func:`feasible_sum_rate` -- C of the env's feasible action for the env's current channels, computed by the
  env itself (:meth:`ris_thz.envs.RISEnv.project`, plain torch): gradients flow through the unit-modulus /
  power projections and, in ``phases`` mode, through the precoder; with b-bit RIS phases the value
  is the realised (quantised) action's and the gradient passes the quantiser by the straight-through
  estimator x + (q(x) - x).detach() (:func:`ris_thz.system.feasible_phases`);
* :func:`differentiable_precoder` -- the env's precoders that are differentiable end to end (``rzf``,
  ``zf_wf``, ``mrt`` and ``wmmse<T>`` = T unrolled WMMSE steps from RZF,
  :func:`ris_thz.beamforming.wmmse.unrolled_wmmse`); ``env`` means the env's own ``env.phases_precoder``;
* :func:`sumrate_step` / :func:`sumrate_update` -- one training step (fresh channels -> policy -> loss = -mean C
  -> optimiser step), free of Hydra; :class:`ris_thz.training.sumrate.SumRateLearner` drives it.
"""

from __future__ import annotations

import torch

from ..beamforming.wmmse import unrolled_iterations
from ..envs import unwrap
from ..envs.solvers import precoder_for_phases
from ..system import sum_rate

Tensor = torch.Tensor

PRECODERS = ("env", "rzf", "zf_wf", "mrt", "wmmse<T>")


def check_precoder_name(name: str) -> str:
    """``name`` if it is one of :data:`PRECODERS` (``wmmse<T>`` with an integer T >= 0), else ValueError."""
    if name in ("env", "rzf", "zf_wf", "mrt") or unrolled_iterations(name) is not None:
        return name
    raise ValueError(f"precoder: expected one of 'env', 'rzf', 'zf_wf', 'mrt' or 'wmmse<T>' (T unrolled WMMSE "
                     f"iterations from RZF, e.g. 'wmmse3'), got {name!r}")


def differentiable_precoder(name: str, h_eff: Tensor, power, noise_power) -> Tensor:
    """F [B, M, K] with tr(F F^H) = P_t for the composite channel h_eff [B, K, M] (``name``: rzf | zf_wf |
    mrt | wmmse<T>): the env's own precoder of that name (:func:`ris_thz.envs.solvers.precoder_for_phases`)."""
    check_precoder_name(name)
    if name == "env":
        raise ValueError("precoder: 'env' is resolved by feasible_action (the env's phases_precoder)")
    return precoder_for_phases(name, h_eff, power, noise_power)


def feasible_action(base_env, action: Tensor, precoder: str = "env") -> tuple[Tensor, list[Tensor], Tensor]:
    """Feasible (F, [theta_i], h_eff) of a raw action [B, D_a] for ``base_env``'s current channels.

    ``precoder="env"`` is exactly what ``env.step`` rewards; any other name of :data:`PRECODERS` replaces the
    env's phases-mode precoder (ignored in ``full`` mode, where F is the action's)."""
    base_env = unwrap(base_env)
    check_precoder_name(precoder)
    return base_env.project(action, base_env._F, base_env._theta, precoder=None if precoder == "env" else precoder,
                            straight_through=True)


def feasible_sum_rate(base_env, action: Tensor, precoder: str = "env") -> Tensor:
    """Sum rate C [B] (bit/s/Hz, eq. sys_6) of the feasible action for the env's current channels.

    Differentiable w.r.t. ``action`` (through the projections and the closed-form / unrolled precoder). With
    ``precoder="env"`` it equals the reward ``env.step`` would return (without penalty / baseline); on a wideband
    env (S subcarriers) it is the per-row rate [B S], whose mean over each env's S rows is that reward (the band
    rate, :func:`ris_thz.system.subcarrier_mean`)."""
    base_env = unwrap(base_env)
    F, _, h_eff = feasible_action(base_env, action, precoder)
    return sum_rate(h_eff, F, base_env._noise)


def sumrate_step(env, policy, optimizer: torch.optim.Optimizer, *, grad_clip: float = 0.0, precoder: str = "env"
                 ) -> tuple[Tensor, Tensor, Tensor, list[Tensor], Tensor]:
    """One critic-free step on fresh channels: (loss, per-channel sum rate [B], F, phases, grad norm).

    ``env.reset()`` (a heldout env draws a new channel batch; the policy must read what the reset returns,
    e.g. ``("channels", ...)`` with ``env.keep_state=true``), ``action = policy(td)["action"]``, loss = -mean_b
    C_b(action), backward, optional gradient-norm clipping (``grad_clip`` > 0, the norm is measured before
    clipping), optimiser step. Returned tensors are detached."""
    policy.train()
    base = unwrap(env)
    td = policy(env.reset())
    F, theta, h_eff = feasible_action(base, td.get("action"), precoder)
    rate = sum_rate(h_eff, F, base._noise)
    loss = -rate.mean()
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    params = [p for group in optimizer.param_groups for p in group["params"] if p.grad is not None]
    if grad_clip and grad_clip > 0:
        norm = torch.nn.utils.clip_grad_norm_(params, float(grad_clip))
    else:
        norm = torch.linalg.vector_norm(torch.stack([p.grad.detach().norm() for p in params])) if params else \
            torch.zeros(())
    optimizer.step()
    return loss.detach(), rate.detach(), F.detach(), [t.detach() for t in theta], norm.detach()


def sumrate_update(env, policy, optimizer: torch.optim.Optimizer, *, grad_clip: float = 0.0,
                   precoder: str = "env", scheduler=None) -> dict:
    """:func:`sumrate_step` (and a ``scheduler`` step) as floats: {"loss", "sum_rate" (batch mean, bit/s/Hz),
    "grad_norm" (before clipping)}."""
    loss, rate, _, _, norm = sumrate_step(env, policy, optimizer, grad_clip=grad_clip, precoder=precoder)
    if scheduler is not None:
        scheduler.step()
    return {"loss": float(loss), "sum_rate": float(rate.mean()), "grad_norm": float(norm)}


__all__ = ["PRECODERS", "check_precoder_name", "differentiable_precoder", "feasible_action", "feasible_sum_rate",
           "sumrate_step", "sumrate_update"]
