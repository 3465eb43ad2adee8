"""The NaN / inf guard every trainer runs after each step (through :func:`ris_thz.training.ddpg.end_of_step`).

:func:`check_finite` checks the step's reward, after an update the losses and every optimiser's gradient, and
before a checkpoint the parameters, with one host sync. A diverged run writes ``<run dir>/failed.json`` and
raises :class:`ris_thz.rundir.TrainingDiverged` (exit code 3) before its state is checkpointed, so the last
good ``checkpoint.pt`` stays.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch

from .state import TrainContext


def guard_state(ctx: TrainContext) -> dict:
    """The guard's memory in ``ctx.extra``: updates already checked, losses seen finite, last checkpoint step."""
    if "nan_guard" not in ctx.extra:
        ctx.extra["nan_guard"] = {"updates": None, "finite_losses": set(),
                                  "checkpoint_step": ctx.state.step - 1 if ctx.resumed else None}
    return ctx.extra["nan_guard"]


def _optimizers(learner) -> list[tuple[str, torch.optim.Optimizer]]:
    """(label, optimiser) of a learner: ``optim_actor`` -> actor, ``optim_critic`` -> critic, ``optimizer`` ->
    policy."""
    found = []
    for name, value in vars(learner).items():
        if isinstance(value, torch.optim.Optimizer):
            label = name.removeprefix("optim_") if name.startswith("optim_") else name
            found.append(("policy" if label == "optimizer" else label, value))
    return found


def _optimizers_cached(guard: dict, learner) -> list[tuple[str, torch.optim.Optimizer, list[torch.Tensor]]]:
    """(label, optimiser, its parameters) of ``learner``, found once per learner and parameter set (the
    per-step search over the learner's attributes was a visible share of a small step)."""
    cached = guard.get("optimizers")
    if cached is not None and cached[0] is learner:
        entries = cached[1]
        if all(len(params) == sum(len(g["params"]) for g in opt.param_groups) for _, opt, params in entries):
            return entries
    entries = [(label, opt, [p for group in opt.param_groups for p in group["params"]])
               for label, opt in _optimizers(learner)]
    guard["optimizers"] = (learner, entries)
    return entries


def _host_numbers(losses: list[torch.Tensor], probed: dict[str, list[torch.Tensor]], device) -> list[float]:
    """The losses' values, then per probed group the largest L2 norm of its tensors (non-finite iff one is), with
    one host sync: one fused norm over every probed tensor and one stack (at one env the separate probes, casts
    and stacks per step were a visible share of the step)."""
    groups = [[t.detach() for t in tensors] for tensors in probed.values()]
    flat = [t for g in groups for t in g]
    norms = list(torch._foreach_norm(flat)) if flat and hasattr(torch, "_foreach_norm") else [t.norm() for t in flat]
    parts = [*losses, *norms]
    if parts and len({(t.dtype, t.device) for t in parts}) == 1:
        numbers = torch.stack(parts).tolist()
    else:
        numbers = torch.stack([t.to(device, torch.float64) for t in parts]).tolist() if parts else []
    out, i = numbers[: len(losses)], len(losses)
    for g in groups:
        chunk = numbers[i: i + len(g)]
        i += len(g)
        bad = [v for v in chunk if not math.isfinite(v)]  # max() of a chunk with a NaN depends on the order
        out.append(bad[0] if bad else max(chunk, default=0.0))
    return out


def _all_finite(tensors: list[torch.Tensor]) -> bool:
    return all(bool(torch.isfinite(t).all()) for t in tensors)


def check_finite(ctx: TrainContext, *, reward: float | None = None, losses: dict | None = None,
                 parameters: bool = True) -> None:
    """Stop a diverging run: the step's mean ``reward``, after updates the ``losses`` and every optimiser's
    gradient, and (``parameters``: before a checkpoint) the trained parameters must be finite (one host sync).
    Otherwise writes ``<run dir>/failed.json`` and raises :class:`~ris_thz.training.state.TrainingDiverged`
    naming the step and the quantities; the caller has not checkpointed this state, so the last good
    ``checkpoint.pt`` stays. With finite gradients and a finite learning rate the parameters stay finite, so
    checking them only before a checkpoint loses nothing.

    A loss reported NaN before it was ever finite is a placeholder (DDPG's actor loss before the first actor
    step), not a divergence; the gradient and parameter checks cover the first update."""
    guard, learner, device = guard_state(ctx), ctx.learner, ctx.device
    names: list[str] = []
    values: list[torch.Tensor] = []
    known: dict[str, float] = {}  # python numbers: no tensor, no sync
    if reward is not None:
        known["reward"] = float(reward)
    optimizers, probed = _optimizers_cached(guard, learner), {}
    updated = learner.num_updates != guard["updates"]
    guard["updates"] = learner.num_updates
    loss_names = []
    if updated:
        for name, value in (losses or {}).items():
            if isinstance(value, torch.Tensor):
                loss_names.append(name)
                values.append(value.detach().reshape(-1)[0])
            else:
                known[name] = float(value)
    for label, opt, params in optimizers:
        if updated:
            probed[f"{label} gradient"] = [p.grad for p in params if p.grad is not None]
        if parameters:
            probed[f"{label} parameters"] = params
    numbers = dict(known)
    if values or probed:
        numbers.update(zip(loss_names + list(probed), _host_numbers(values, probed, device)))  # the one host sync
    names = ([n for n in ("reward",) if n in known] + [n for n in (losses or {}) if n in numbers]
             + list(probed))  # the order of the report: reward, losses, gradients, parameters
    bad = []
    for name, value in ((n, numbers[n]) for n in names):
        if math.isfinite(value) or (name in probed and _all_finite(probed[name])):  # finite, or a norm overflow
            if name in (losses or {}):
                guard["finite_losses"].add(name)
            continue
        if name in (losses or {}) and math.isnan(value) and name not in guard["finite_losses"]:
            continue  # a placeholder, not a divergence
        bad.append((name, value))
    if bad:
        _diverged(ctx, bad, [(label, opt) for label, opt, _ in optimizers])


_SHORT_KEYS = {"scenario.tx_power_w": "tx_power_w", "scenario.distance_m": "distance", "csi.nmse": "csi_nmse"}


def _short_key(cfg, path: str) -> str:
    """The key a user types for ``path``: the paper's short key when it holds the same value (the effective
    config has its interpolations resolved), else the dotted path."""
    from omegaconf import OmegaConf  # noqa: PLC0415

    short = _SHORT_KEYS.get(path)
    try:
        if short is not None and OmegaConf.select(cfg, short) == OmegaConf.select(cfg, path):
            return short
    except Exception:  # noqa: BLE001  (not a config: the dotted path)
        pass
    return path


def _all_finite_tensors(tensors) -> bool:
    return all(t is None or bool(torch.isfinite(torch.view_as_real(t) if t.is_complex() else t).all())
               for t in tensors)


def input_culprit(ctx: TrainContext) -> tuple[str, str] | None:
    """(the key, what is wrong) when the env's inputs -- P_t, the noise power, the channels, the CSI estimate --
    are not finite in the env's dtype, else None. Run only when a reward is non-finite (cheap: one pass over the
    current channels), so that a physical input out of range is named instead of blaming training."""
    env = getattr(ctx.env, "base_env", ctx.env)
    cfg, power = ctx.cfg, getattr(env, "power", None)
    if power is None or not hasattr(env, "_H"):
        return None
    scenario = getattr(cfg, "scenario", None)
    iid = getattr(scenario, "kind", None) == "iid"
    power_key = _short_key(cfg, "scenario.snr_db" if iid else "scenario.tx_power_w")
    noise_key = _short_key(cfg, "scenario.noise_figure_db")
    rdtype = getattr(env, "rdtype", torch.float32)
    noise = getattr(env, "_noise", None)
    if not math.isfinite(power) or not bool(torch.isfinite(torch.tensor(power, dtype=rdtype))):
        return power_key, f"P_t = {power:g} W is not finite in the env's {str(rdtype).removeprefix('torch.')}"
    if noise is not None:
        noise = noise.detach()
        if not bool(torch.isfinite(noise).all()) or not bool((noise > 0).all()):
            return noise_key, (f"the noise power sigma^2 = {float(noise.min()):g} .. {float(noise.max()):g} W is "
                               "not finite and > 0 (also check scenario.noise_psd_dbm_hz, scenario.bandwidth_hz)")
        snr_scale = power / float(noise.min())
        if not bool(torch.isfinite(torch.tensor(snr_scale, dtype=rdtype))):
            return power_key, (f"P_t / sigma^2 = {snr_scale:g} overflows the env's "
                               f"{str(rdtype).removeprefix('torch.')}")
    if not _all_finite_tensors([*list(env._H), getattr(env, "_g", None), getattr(env, "_w", None)]):
        return _short_key(cfg, "scenario.distance_m"), ("the channels are not finite (check distance and the "
                                                         "scenario's geometry, frequency and losses)")
    est = getattr(env, "_est", None)
    if est is not None and not _all_finite_tensors([*list(est.H), est.g, est.w]):
        return _short_key(cfg, "csi.nmse"), "the CSI estimates are not finite"
    return None


def _diverged(ctx: TrainContext, bad: list[tuple[str, float]], optimizers) -> None:
    from ..rundir import FAILED_NAME, TrainingDiverged, write_json_atomic  # noqa: PLC0415

    state, guard = ctx.state, guard_state(ctx)
    culprit = None
    if any(name == "reward" for name, _ in bad):
        try:
            culprit = input_culprit(ctx)
        except Exception:  # noqa: BLE001  (the check must never hide the divergence itself)
            culprit = None
    quantities = {}
    for name, value in bad:
        if name.endswith(" gradient"):  # report the gradient's L2 norm (float64: no overflow)
            opt = dict(optimizers)[name.removesuffix(" gradient")]
            grads = [p.grad.detach().double() for g in opt.param_groups for p in g["params"] if p.grad is not None]
            norm = float(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads])))
            quantities[f"{name} norm"] = norm
        elif name.endswith(" parameters"):
            quantities[name] = "non-finite"
        else:
            quantities[name] = value
    what = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in quantities.items())
    run_dir = getattr(ctx.logger, "run_dir", None)
    step_kept = guard["checkpoint_step"]
    kept = (f"checkpoint.pt of step {step_kept} kept" if step_kept is not None else
            "no checkpoint was written before")
    record = {"status": "failed", "reason": "non-finite training quantity", "step": state.step,
              "episode": state.episode, "quantities": {k: str(v) if isinstance(v, float) else v
                                                         for k, v in quantities.items()},
              "last_checkpoint_step": step_kept, "label": ctx.label}
    message = f"training diverged at step {state.step}: {what}; {kept}"
    hint = " (lower lr or set agent.grad_clip)"
    if culprit is not None:  # the inputs, not training (a key out of range that validation let through)
        key, problem = culprit
        record.update(reason="non-finite input", key=key)
        message = f"{key}: {problem}, so the reward at step {state.step} is not finite ({what}); {kept}"
        hint = f" (an input out of range, not training: change {key})"
    record["message"] = message + hint
    if run_dir is not None:
        path = Path(run_dir) / FAILED_NAME
        record["message"] = f"{message}; run marked failed in {path}{hint}"
        try:
            write_json_atomic(path, record)
        except OSError:  # the record cannot be written: say so only in the message
            record["message"] = f"{message}; could not write {path}{hint}"
    message = record["message"]
    raise TrainingDiverged(message, record)
