"""Critic-free training on the exact, differentiable sum rate (no replay, no exploration, no value function).

The beamforming problem is a one-step contextual bandit whose reward is a known, differentiable function of
the action: C(a; channel) = sum_k log2(1 + rho_k) of the env's feasible action (eq. sys_6). A policy can
therefore be trained by plain gradient ascent on E_channel[C(pi(channel); channel)] (Jiang, Cheng, Yu, JSAC
2021; PODS, Zamora et al. 2021) with fresh channels in every batch. This module holds

* :func:`feasible_sum_rate` -- C of the env's feasible action for the env's current channels; gradients flow
  through the unit-modulus / power projections (:meth:`ris_thz.envs.RISEnv.project`) and, in ``phases``
  mode, through the closed-form precoder;
* :func:`differentiable_precoder` -- the precoders usable inside that objective: the env's own
  (``"env"``: ``env.phases_precoder``), ``rzf``, ``zf_wf``, ``mrt`` and ``wmmse<T>`` = T unrolled WMMSE
  iterations (Shi et al. 2011) started from RZF, differentiable end to end (``wmmse3`` is the default
  recommendation at the THz scenarios' low SNR, where RZF spreads power over users that the sum-rate optimum
  switches off);
* :func:`sumrate_update` -- one training step (fresh channels -> policy -> loss = -mean C -> Adam step), free
  of Hydra, for a training loop owned by the caller.

Every precoder here runs on the normalised problem h <- h sqrt(P_t) / sigma_n (unit noise, unit power; SINRs
and rates are invariant), so THz channel entries ~1e-6 never meet a float32 matrix inverse at 1e-12 scale.
"""

from __future__ import annotations

import re

import torch

from ..beamforming.linear import mrt, rzf, zf_water_filling
from ..beamforming.wmmse import mmse_receivers_and_weights, wmmse_precoder_step
from ..system import cascaded_channel, normalize_power, project_unit_modulus, sum_rate

Tensor = torch.Tensor

PRECODERS = ("env", "rzf", "zf_wf", "mrt", "wmmse<T>")
_WMMSE = re.compile(r"^wmmse(\d+)$")


def check_precoder_name(name: str) -> str:
    """``name`` if it is one of :data:`PRECODERS` (``wmmse<T>`` with an integer T >= 0), else ValueError."""
    if name in ("env", "rzf", "zf_wf", "mrt") or _WMMSE.match(str(name)):
        return name
    raise ValueError(f"precoder: expected one of 'env', 'rzf', 'zf_wf', 'mrt' or 'wmmse<T>' (T unrolled WMMSE "
                     f"iterations from RZF, e.g. 'wmmse3'), got {name!r}")


def _noise_column(noise, like: Tensor) -> Tensor:
    """sigma^2 as a [B, 1, 1] (or scalar) real tensor on ``like``'s device."""
    n = torch.as_tensor(noise, dtype=like.real.dtype, device=like.device)
    return n.reshape(-1, 1, 1) if n.ndim else n


def unrolled_wmmse(h: Tensor, iters: int, F0: Tensor | None = None) -> Tensor:
    """``iters`` WMMSE block updates (u, omega) -> F on a normalised channel (unit noise, unit power).

    Differentiable: no early stop, no data-dependent branching. F0 defaults to RZF. Returns F [B, M, K] with
    tr(F F^H) = 1."""
    F = rzf(h, 1.0, 1.0) if F0 is None else normalize_power(F0, 1.0)
    for _ in range(int(iters)):
        u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
        F = wmmse_precoder_step(h, u, omega, 1.0, 1.0)
    return F


def differentiable_precoder(name: str, h_eff: Tensor, power, noise_power) -> Tensor:
    """F [B, M, K] with tr(F F^H) = P_t for the composite channel h_eff [B, K, M] (``name``: rzf | zf_wf |
    mrt | wmmse<T>), computed on the normalised problem and scaled back."""
    check_precoder_name(name)
    if name == "env":
        raise ValueError("precoder: 'env' is resolved by feasible_action (the env's phases_precoder)")
    real = h_eff.real.dtype
    P = torch.as_tensor(power, dtype=real, device=h_eff.device)
    scale = (P.reshape(-1, 1, 1) if P.ndim else P) / _noise_column(noise_power, h_eff)
    h = h_eff * scale.sqrt().to(h_eff.dtype)
    if name == "rzf":
        Fn = rzf(h, 1.0, 1.0)
    elif name == "zf_wf":
        Fn = zf_water_filling(h, 1.0, 1.0)
    elif name == "mrt":
        Fn = mrt(h, 1.0)
    else:
        Fn = unrolled_wmmse(h, int(_WMMSE.match(name).group(1)))
    return normalize_power(Fn, power)


def _base(env):
    """The :class:`~ris_thz.envs.RISEnv` under a TransformedEnv (or the env itself)."""
    return getattr(env, "base_env", env)


def feasible_action(base_env, action: Tensor, precoder: str = "env") -> tuple[Tensor, list[Tensor], Tensor]:
    """Feasible (F, [theta_i], h_eff) of a raw action [B, D_a] for ``base_env``'s current channels.

    ``precoder="env"`` is exactly :meth:`RISEnv.project` (what ``env.step`` rewards); any other name of
    :data:`PRECODERS` replaces the env's phases-mode precoder (ignored in ``full`` mode, where F is the
    action's)."""
    base_env = _base(base_env)
    check_precoder_name(precoder)
    if precoder == "env" or base_env.full:
        return base_env.project(action, base_env._F, base_env._theta)
    if base_env.cfg.residual:
        a = base_env.cfg.residual_scale
        _, theta_raw = base_env.decode_action(action.to(base_env.rdtype))
        theta = [project_unit_modulus(tp + a * t) for tp, t in zip(base_env._theta, theta_raw)]
    else:
        _, theta_raw = base_env.decode_action(action.to(base_env.rdtype))
        theta = [project_unit_modulus(t) for t in theta_raw]
    h_eff = cascaded_channel(base_env._H, base_env._g, base_env._w, theta)
    F = differentiable_precoder(precoder, h_eff, base_env.power, base_env._noise)
    return F, theta, h_eff


def feasible_sum_rate(base_env, action: Tensor, precoder: str = "env") -> Tensor:
    """Sum rate C [B] (bit/s/Hz, eq. sys_6) of the feasible action for the env's current channels.

    Differentiable w.r.t. ``action`` (through the projections and the closed-form / unrolled precoder). With
    ``precoder="env"`` it equals the reward ``env.step`` would return (without penalty / baseline)."""
    base_env = _base(base_env)
    F, _, h_eff = feasible_action(base_env, action, precoder)
    return sum_rate(h_eff, F, base_env._noise)


def sumrate_update(env, policy, optimizer: torch.optim.Optimizer, *, grad_clip: float = 0.0,
                   precoder: str = "env", scheduler=None) -> dict:
    """One critic-free training step on fresh channels.

    ``env.reset()`` (a heldout env draws a new channel batch; the policy must read what the reset returns,
    e.g. ``("channels", ...)`` with ``env.keep_state=true``), ``action = policy(td)["action"]``,
    loss = -mean_b C_b(action) (:func:`feasible_sum_rate` with ``precoder``), backward, optional gradient-norm
    clipping (``grad_clip`` > 0), optimizer (and ``scheduler``) step.

    Returns:
        {"loss", "sum_rate" (batch mean, bit/s/Hz), "grad_norm" (before clipping)} as floats.
    """
    policy.train()
    td = env.reset()
    td = policy(td)
    rate = feasible_sum_rate(_base(env), td.get("action"), precoder)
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
    if scheduler is not None:
        scheduler.step()
    return {"loss": float(loss.detach()), "sum_rate": float(rate.detach().mean()), "grad_norm": float(norm)}


__all__ = ["PRECODERS", "check_precoder_name", "differentiable_precoder", "feasible_action", "feasible_sum_rate",
           "sumrate_update", "unrolled_wmmse"]
