"""Serving the learned router (:mod:`ris_thz.agents.router`) on RIS network channels: its single action, a
trained one back from its checkpoint, and a run's summary beside the network's solvers (train and evaluate
apps; training lives in :mod:`ris_thz.training.router`)."""

from __future__ import annotations

import time

import torch

from ..agents.router import RouterPolicy, as_router_config
from ..beamforming.base import composite_channel, normalise
from ..channel import Channels, make_generator, tx_power_w
from ..channel.config import as_scenario_config
from ..system import normalize_power, random_phases, sum_rate

Tensor = torch.Tensor


def is_network(cfg) -> bool:
    """Whether the run's scenario is a RIS network (``scenario.kind=network``); ``cfg``: any mapping (a composed
    config or a checkpoint's plain dict)."""
    scenario = cfg.get("scenario") or {}
    return str(scenario.get("kind", "") or "") == "network"



def router_action(actor: RouterPolicy, channels: Channels, *, power: float, precoder_steps: int | None = None,
                  timing: dict | None = None) -> tuple[Tensor, Tensor, list[Tensor]]:
    """The router's single action on ``channels`` (one forward pass, the evaluation precoder by default):
    (sum rate [B] float64 on CPU, F [B, M, K] with tr(F F^H) = P_t, phases R x [B, N]). ``timing`` gets
    ``inference_ms_per_channel`` (features, network, ascent steps and precoder)."""
    steps = actor.cfg.eval_precoder_steps if precoder_steps is None else int(precoder_steps)
    actor.eval()
    _sync(channels.device)
    t0 = time.perf_counter()
    with torch.no_grad():
        problem, sqrt_p = normalise(channels, power, None, make_generator(0, channels.device))
        phases, F, _ = actor(problem, steps)
        F = normalize_power(F, sqrt_p.square())
    _sync(channels.device)
    if timing is not None:
        timing["inference_ms_per_channel"] = 1e3 * (time.perf_counter() - t0) / channels.batch_size
    rate = sum_rate(composite_channel(channels, phases), F, channels.noise_tensor())
    return rate.detach().double().cpu(), F, phases


def random_phase_rate(channels: Channels, *, power: float, seed: int, precoder_steps: int) -> tuple[Tensor, float]:
    """(sum rate [B], ms per channel) of one uniform random phase draw per RIS with the router's precoder."""
    from ..beamforming.wmmse import unrolled_wmmse

    t0 = time.perf_counter()
    gen = make_generator(int(seed), channels.device)
    phases = random_phases(channels.batch_size, channels.network.ris_elements, generator=gen,
                           device=channels.device, dtype=channels.w.dtype)
    h = composite_channel(channels, phases)
    noise = channels.noise_tensor()
    F = unrolled_wmmse(h, precoder_steps, power, noise)
    rate = sum_rate(h, F, noise).double().cpu()
    return rate, 1e3 * (time.perf_counter() - t0) / channels.batch_size


def network_summary(*, label: str, channels: Channels, seed: int, power: float, bandwidth_hz: float, schemes,
                    single_rate: Tensor, single_ms: float, precoder_steps: int, tries: int = 1) -> dict:
    """summary.json's body for a router run (keys as :func:`ris_thz.evaluation.summary.policy_summary`):
    ``schemes`` (each scheme's mean / CI / ms per channel, the router as ``label``, random phases as
    ``random_phases``), ``ratio_to`` / ``ratio_to_best_classical`` of the router, and
    ``policy_single_action`` with its ratios, ms per channel and the random draw beside it."""
    from .schemes import run_schemes, scheme_rows
    from .summary import learner_comparison, ratios, scheme_table

    skipped: dict[str, str] = {}
    rows = run_schemes(channels, list(schemes), power=power, bandwidth_hz=bandwidth_hz, seed=seed, skipped=skipped)
    rnd, rnd_ms = random_phase_rate(channels, power=power, seed=seed + 2, precoder_steps=precoder_steps)
    rows += scheme_rows("random_search_1", rnd, bandwidth_hz=bandwidth_hz, solve_time_ms=rnd_ms)
    rows += scheme_rows(label, single_rate, bandwidth_hz=bandwidth_hz, solve_time_ms=single_ms)
    table = scheme_table(rows)
    summary: dict = {"mode": "heldout", "label": label, "eval_channels": channels.batch_size, "eval_seed": seed,
                     "eval_refine_steps": int(tries), "schemes": table, "skipped_schemes": skipped, "csi": None}
    classical, comparison = learner_comparison(table, label)
    summary.update(comparison)
    entry = {"mean_sum_rate": float(single_rate.double().mean()), "ms_per_channel": float(single_ms),
             "random_phases_mean_sum_rate": float(rnd.mean())}
    if classical:
        entry["ratio_to"] = ratios(entry["mean_sum_rate"], classical)
        entry["ms_ratio_to"] = {k: v["mean_solve_time_ms"] / single_ms for k, v in classical.items()
                                if single_ms > 0 and v.get("mean_solve_time_ms")}
    summary["policy_single_action"] = entry
    return summary


def load_router(checkpoint, device) -> tuple[RouterPolicy, dict]:
    """(the trained router in eval mode, its run config as the checkpoint's plain dict) from a checkpoint or run
    dir."""
    from ..checkpoint import load_checkpoint

    state = load_checkpoint(checkpoint, map_location=device)
    cfg = state["config"]  # resolved when it was saved
    actor = RouterPolicy(as_router_config(cfg["network"])).to(device)
    actor.load_state_dict(state["agent"]["actor"])
    actor.eval()
    return actor, cfg


def router_checkpoint_action(checkpoint, channels: Channels, *, device, timing: dict | None = None
                             ) -> tuple[Tensor, Tensor, list[Tensor]]:
    """:func:`router_action` of the router in ``checkpoint`` (a run dir or .pt file) on ``channels`` at the
    run's P_t, as :func:`ris_thz.training.policy.evaluate_policy` serves a chain policy; ``timing`` gets
    ``load_ms`` (checkpoint load and network build) and ``inference_ms_per_channel``."""
    t0 = time.perf_counter()
    actor, cfg = load_router(checkpoint, device)
    if not is_network(cfg):
        raise ValueError("checkpoint: not a learned router (its scenario is a RIS chain) for these network channels")
    load_ms = 1e3 * (time.perf_counter() - t0)
    out = router_action(actor, channels.to(device), power=tx_power_w(as_scenario_config(cfg["scenario"])),
                        timing=timing)
    if timing is not None:
        timing["load_ms"] = load_ms
    return out


def _sync(device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)




__all__ = ["is_network", "load_router", "network_summary", "random_phase_rate", "router_action",
           "router_checkpoint_action"]
