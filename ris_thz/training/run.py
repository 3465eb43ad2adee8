"""One training run, whatever the agent: config -> env -> learner -> registered trainer -> checkpoint ->
held-out evaluation -> ``summary.json``.

Modes (the result is always labelled ``<algorithm>_<mode>``, never mixed):
  * ``heldout``: train on fresh channels, then run the trained policy on a held-out seeded channel set (seed
    ``seed + budget.eval_seed_offset``) for ``budget.eval_refine_steps`` steps per channel from the initial
    action and keep the best feasible action (paper IV.C);
  * ``online``: the env serves the evaluation channel set itself (env b <-> channel b); the result is the best
    feasible action reached per channel within the training budget (exploration included).
Both are compared against ``eval_schemes`` and random search with as many tries on the very same channels.
Wideband (``subcarriers`` > 1): the held-out set is wideband, every rate is the band rate and the
classical schemes are the wideband ones (:mod:`ris_thz.evaluation.wideband`).
"""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from ..channel import tx_power_w
from ..channel.config import as_scenario_config
from ..channel.csi import estimate_or_none
from ..channel.wideband import realisations_of
from ..checkpoint import CHECKPOINT_NAME, load_checkpoint, save_checkpoint
from ..config import effective_config, resolve_device, structured_config
from ..envs import make_env
from ..evaluation import heldout_set
from ..evaluation.summary import format_summary, key_metrics, objective_value, policy_summary
from ..logger import MetricsLogger
from ..preflight import check_train_memory
from ..rundir import (STOP, RunInterrupted, multirun_job, prepare_run_dir, safe_print, signal_name,
                      write_json_atomic)
from ..runtime import usable_cores
from .ddpg import METRIC_FIELDS
from .policy import evaluate_learner, policy_steps
from .registry import get_agent
from .resume import REPLAY_NAME, load_rng_state, rng_state
from ..evaluation.router import is_network
from .router import NetworkBatches, build_router, network_defaults
from .state import RunState, TrainContext

log = logging.getLogger(__name__)


def resolve_run(cfg: DictConfig, out_dir: str | Path, state: dict | None = None
                ) -> tuple[DictConfig, Path, dict | None]:
    """(effective config, run dir, checkpoint state or None): a resumed run continues with the config it
    started with, in its own dir; ``state``: its checkpoint when the caller has read it already."""
    if not cfg.get("resume"):
        network_defaults(cfg)  # a RIS network scenario trains the learned router (training.router)
        check_composed(cfg)
        check_train_memory(cfg, only=("num_envs",))  # before the replay check, which would blame its buffer
        return effective_config(cfg), Path(out_dir), None
    if state is None:
        state = load_checkpoint(cfg.resume)
    saved = structured_config(state["config"])
    with open_dict(saved):
        saved.resume = cfg.resume
    run_dir = Path(cfg.resume) if Path(cfg.resume).is_dir() else Path(cfg.resume).parent
    load_replay_file(run_dir, state)
    return saved, run_dir, state


def check_composed(cfg: DictConfig) -> None:
    """What the effective config would replace silently: ``env.episode_steps`` < 1 (training takes T from
    ``budget.episode_steps``) and a scheme listed twice in ``eval_schemes`` (ValueError naming the key)."""
    steps = cfg.env.get("episode_steps") if "env" in cfg else None
    if isinstance(steps, int) and not isinstance(steps, bool) and steps < 1:
        raise ValueError(f"env.episode_steps: must be an integer >= 1, got {steps} (training takes the episode "
                         "length T from budget.episode_steps: set budget.episode_steps=<T>)")
    schemes = list(cfg.get("eval_schemes") or [])
    twice = sorted({s for s in schemes if schemes.count(s) > 1})
    if twice:
        raise ValueError(f"eval_schemes: {', '.join(twice)} listed more than once; give each scheme once")


def set_threads(cfg: DictConfig) -> None:
    """``budget.num_threads`` (> 0) torch intra-op threads, capped to the cores this process may use with a
    warning (more threads than cores only oversubscribes them: 28x slower on 2 cores at 1024; and 100000
    segfaults inside OpenMP)."""
    threads = int(cfg.budget.num_threads)
    if threads <= 0:
        return
    cores = usable_cores()
    if threads > cores:
        log.warning("budget.num_threads: %d > the %d core(s) this process may use; using %d", threads, cores, cores)
        threads = cores
    torch.set_num_threads(threads)


def checkpoint(path: Path, ctx: TrainContext) -> None:
    """The checkpoint schema: config, sizes, learner, learning rates, run state, RNG, observation stats and the
    trainer's own part (:mod:`.resume`: env, collector carrier); the replay buffer goes to ``replay.pt`` beside
    it, written first and tagged with the step, so a checkpoint never points at a newer buffer."""
    cfg, env, learner, state = ctx.cfg, ctx.env, ctx.learner, ctx.state
    trainer = dict(ctx.trainer_state()) if ctx.trainer_state is not None else {}
    skipped = "replay" in trainer and trainer["replay"] is None  # above budget.checkpoint_replay_max_gib
    replay = trainer.pop("replay", None)
    if replay is not None:
        save_checkpoint(path.parent / REPLAY_NAME, {"step": state.step, "replay": replay})
    save_checkpoint(path, {
        "config": OmegaConf.to_container(cfg, resolve=True),
        **_spec_dims(env),
        "agent": learner.state_dict(), "lrs": learner.lrs(), **state.state_dict(), **rng_state(ctx.device),
        "norm_stats": getattr(env, "norm_stats", None), "trainer": trainer,
        "replay_step": state.step if replay is not None else None, "replay_skipped": skipped,
    })


def _spec_dims(env) -> dict:
    """The env's observation and action sizes (None for the router's channel source, which has neither)."""
    if not hasattr(env, "observation_spec"):
        return {"obs_dim": None, "action_dim": None}
    return {"obs_dim": int(env.observation_spec["observation"].shape[-1]), "action_dim": int(env.action_spec.shape[-1])}


def load_replay_file(run_dir: Path, state: dict) -> None:
    """Attach ``replay.pt`` to a resumed run's checkpoint state when it belongs to that checkpoint's step;
    otherwise warn that the run refills an empty buffer (not an exact continuation)."""
    step = state.get("replay_step")
    if state.get("replay_skipped"):
        warnings.warn("resume: the replay buffer was larger than budget.checkpoint_replay_max_gib and not saved: "
                      "the resumed run starts with an empty buffer (not an exact continuation)", stacklevel=2)
    if step is None:
        return
    file = run_dir / REPLAY_NAME
    saved = load_checkpoint(file, key="resume") if file.is_file() else None
    if saved is None or saved.get("step") != step:
        warnings.warn(f"resume: {file} is missing or not from step {step}: the resumed run starts with an empty "
                      "replay buffer (not an exact continuation)", stacklevel=2)
        return
    state.setdefault("trainer", {})["replay"] = saved["replay"]


def run(cfg: DictConfig, out_dir: str | Path, *, progress: bool = True,
        resume_state: dict | None = None) -> dict[str, Any]:
    """Train, checkpoint, evaluate; returns the summary dict (also written to ``summary.json``).
    ``resume_state``: the checkpoint of ``cfg.resume`` when the caller has read it (read here otherwise)."""
    cfg, out_dir, resume_state = resolve_run(cfg, out_dir, resume_state)
    device = resolve_device(cfg.device)
    check_train_memory(cfg)  # pre-flight: refused with the dominating key before anything is allocated
    set_threads(cfg)
    torch.manual_seed(int(cfg.seed))
    out = prepare_run_dir(out_dir, cfg)
    spec = get_agent(cfg.agent.algorithm)
    label = f"{spec.name}_{cfg.mode}"

    eval_set, eval_seed = heldout_set(cfg, device)
    if is_network(cfg):  # the env holds a chain: the router trains from sampled channel batches
        env = NetworkBatches(cfg, int(cfg.num_envs), device)
    else:
        env = make_env(cfg, batch_size=int(cfg.num_envs), device=device,
                       channels=eval_set if cfg.mode == "online" else None,
                       estimates=estimate_or_none(eval_set, cfg.get("csi"), eval_seed) if cfg.mode == "online"
                       else None)
    env.set_seed(int(cfg.seed))
    learner = build_router(env, cfg, device) if is_network(cfg) else spec.build(env, cfg, device)
    state = RunState.start(int(env.batch_size[0]), device)
    if resume_state is not None:
        learner.load_state_dict(resume_state["agent"])
        learner.set_lrs(resume_state["lrs"])
        state.load_state_dict(resume_state)
        load_rng_state(resume_state, device)

    job = multirun_job()  # a sweep's jobs: one wandb group, their overrides in the HParams rows
    logger = MetricsLogger(out, METRIC_FIELDS, backend=cfg.logger.backend, project=cfg.logger.project,
                           mode=cfg.logger.mode, run_name=out.name, config=OmegaConf.to_container(cfg, resolve=True),
                           resume_step=state.step if resume_state is not None else None,
                           group=str(job[0]) if job else None)
    try:
        ctx = TrainContext(cfg, env, learner, state, logger, save=lambda: checkpoint(out / CHECKPOINT_NAME, ctx),
                           device=device, label=label, resumed=resume_state is not None, progress=progress,
                           resume_state=resume_state)
        t_train = time.perf_counter()
        with STOP.deferring():  # SIGINT / SIGTERM: the trainer stops at the end of its step
            stats = spec.train(ctx)
        ctx.save()
        t_eval = time.perf_counter()
        if STOP.requested is not None:
            name = signal_name(STOP.requested)
            raise RunInterrupted(STOP.requested, f"{name} at step {state.step} of {ctx.total_steps}: "
                                 f"{CHECKPOINT_NAME} saved in {out}; continue with resume={out}")
        summary = evaluate_run(cfg, label, eval_set, eval_seed, state, device, learner,
                               getattr(env, "norm_stats", None))
        summary["train"] = train_summary(stats, state, learner, int(env.batch_size[0]))
        n = realisations_of(eval_set)  # wall time of each phase; every scheme's share from its ms per channel
        summary["phase_seconds"] = {"train": t_eval - t_train, "evaluate": time.perf_counter() - t_eval,
                                    "schemes": {k: 1e-3 * v["mean_solve_time_ms"] * n for k, v in
                                                summary["schemes"].items() if v.get("mean_solve_time_ms")}}
        write_json_atomic(out / "summary.json", summary)
        logger.log_summary({f"{label}_mean_sum_rate": summary["schemes"][label]["mean_sum_rate"],
                            "ratio_to_best_classical": summary.get("ratio_to_best_classical") or float("nan")})
        logger.log_hparams(run_hparams(cfg, job[1] if job else []), final_metrics(summary, cfg))
    finally:
        logger.close()
    if progress:
        safe_print(format_summary(summary, out))
    return summary


def evaluate_run(cfg: DictConfig, label: str, eval_set, eval_seed: int, state: RunState, device, learner,
                 norm_stats: dict | None) -> dict:
    """The run's result on its held-out set (online: the best action reached in training; heldout: the
    trained ``learner``'s best of ``budget.eval_refine_steps`` steps, served as its checkpoint would be:
    :func:`.policy.evaluate_learner` with the training env's ``norm_stats``) and its single action, beside the
    classical schemes and random search with as many tries."""
    scenario = as_scenario_config(cfg.scenario)
    if is_network(cfg):  # the router's single action beside the network's solvers
        return router_run_summary(cfg, label, eval_set, eval_seed, learner)
    steps = policy_steps(cfg)
    estimates = estimate_or_none(eval_set, cfg.get("csi"), eval_seed)  # imperfect CSI: what all schemes see
    t0 = time.perf_counter()
    single = None
    timing: dict = {}  # the policy's inference per channel, its env build apart
    if cfg.mode == "online":
        rate, tries = state.best.sum_rate.cpu(), state.step
    else:
        rate, _, phases = evaluate_learner(learner, cfg, eval_set, norm_stats=norm_stats, refine_steps=steps,
                                           device=device, estimates=estimates, timing=timing)
        tries = steps
        if steps == 1 and not float(cfg.agent.get("eval_noise_sigma", 0.0)):
            single, single_phases = rate, phases  # one noiseless step is the single action: do not run it twice
    ms = timing.get("inference_ms_per_channel", 1e3 * (time.perf_counter() - t0) / realisations_of(eval_set))
    single_timing: dict = dict(timing) if single is not None else {}
    if single is None:
        single, _, single_phases = evaluate_learner(learner, cfg, eval_set, norm_stats=norm_stats, refine_steps=1,
                                                    device=device, noise_sigma=0.0, estimates=estimates,
                                                    timing=single_timing)
    if int(scenario.subcarriers) > 1:  # wideband: band rates beside the wideband schemes on the same draws
        from ..evaluation.wideband import wideband_heldout, wideband_policy_summary

        _, centre = wideband_heldout(scenario, realisations_of(eval_set), eval_seed, device)  # f_c, same draws
        return wideband_policy_summary(label=label, mode=cfg.mode, band=eval_set, centre=centre, seed=eval_seed,
                                       power=tx_power_w(scenario), bandwidth_hz=float(scenario.bandwidth_hz),
                                       schemes=list(cfg.eval_schemes or []), policy_rate=rate, policy_ms=ms,
                                       single_rate=single, tries=int(tries), refine_steps=steps,
                                       precoder=search_precoder(cfg), ris_ttd=bool(scenario.ris_ttd))
    return policy_summary(label=label, mode=cfg.mode, channels=eval_set, seed=eval_seed, power=tx_power_w(scenario),
                          bandwidth_hz=float(scenario.bandwidth_hz), schemes=list(cfg.eval_schemes or []),
                          policy_rate=rate, policy_ms=ms, single_rate=single, tries=int(tries), refine_steps=steps,
                          precoder=search_precoder(cfg), single_phases=single_phases,
                          polish_solver=str(cfg.budget.eval_polish_solver),
                          polish_iters=int(cfg.budget.eval_polish_iters), estimates=estimates,
                          csi=cfg.get("csi"), single_timing=single_timing)


def router_run_summary(cfg: DictConfig, label: str, eval_set, eval_seed: int, learner) -> dict:
    """A router run's summary: its held-out single action (one forward pass) beside ``eval_schemes`` and random
    phases on ``eval_set`` (:func:`ris_thz.evaluation.router.network_summary`)."""
    from ..evaluation.router import network_summary, router_action

    scenario = as_scenario_config(cfg.scenario)
    timing: dict = {}
    rate, _, _ = router_action(learner.actor, eval_set, power=tx_power_w(scenario), timing=timing)
    return network_summary(label=label, channels=eval_set, seed=eval_seed, power=tx_power_w(scenario),
                           bandwidth_hz=float(scenario.bandwidth_hz), schemes=list(cfg.eval_schemes or []),
                           single_rate=rate, single_ms=timing["inference_ms_per_channel"],
                           precoder_steps=int(learner.actor.cfg.eval_precoder_steps))


def search_precoder(cfg: DictConfig) -> str:
    """The precoder random search pairs with its phases: the learner's own in phases mode (closed forms and
    wmmse<T>), else the closed-form default."""
    from ..beamforming.solvers import is_fixed_phase_precoder

    name = str(cfg.env.phases_precoder)
    return name if cfg.env.action_mode == "phases" and is_fixed_phase_precoder(name) else "auto"


def train_summary(stats: dict, state: RunState, learner, num_envs: int) -> dict:
    seconds = stats.get("seconds", 0.0)
    per_s = (lambda n: n / seconds if seconds > 0 else None)
    return {
        "env_steps": state.step, "frames": state.frames, "episodes": state.episode, "updates": learner.num_updates,
        "seconds_this_session": seconds, "env_steps_per_s": per_s(stats.get("train_steps", 0)),
        "frames_per_s": per_s(stats.get("train_steps", 0) * num_envs),
        "updates_per_s": per_s(stats.get("train_updates", 0)), "average_reward": state.average_reward,
        **peak_memory(),
    }


def peak_memory() -> dict:
    """Peak resident memory of this process so far (GiB; Linux ru_maxrss is in KiB) and, on a GPU, the peak
    allocated CUDA memory."""
    out = {}
    try:
        import resource

        out["peak_rss_gib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    except (ImportError, OSError):
        pass
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        out["peak_cuda_gib"] = torch.cuda.max_memory_allocated() / 2**30
    return out


# the keys every run shows in a dashboard's parameter columns, beside those its command line set
HPARAM_KEYS = ("agent.name", "network.name", "scenario.name", "budget.name", "hop", "users", "antennas",
               "ris_elements", "distance", "lr", "num_envs", "seed", "objective")


def run_hparams(cfg: DictConfig, overrides: list[str]) -> dict[str, Any]:
    """The run's parameters for a dashboard (TensorBoard's HParams columns): :data:`HPARAM_KEYS` and every key of
    ``overrides`` (a sweep job's: its swept values) with its value in ``cfg``; a group choice (``agent=ddpg``,
    ``+experiment=...``) or a list as its text."""
    given = {}
    for override in overrides:
        key, sep, text = override.partition("=")
        if sep and not key.startswith("hydra"):
            given[key.lstrip("+~")] = text
    out: dict[str, Any] = {}
    for key in dict.fromkeys([*HPARAM_KEYS, *given]):
        value = OmegaConf.select(cfg, key, default=None)
        if isinstance(value, (bool, int, float, str)):
            out[key] = value
        elif key in given:
            out[key] = given[key]
        elif value is None:
            out[key] = "null"
    return out


def final_metrics(summary: dict, cfg: DictConfig) -> dict[str, float]:
    """The run's final numbers for a dashboard: the sweep table's (:func:`key_metrics`) and the ``objective`` the
    app returns (absent when the summary cannot give it)."""
    out = key_metrics(summary)
    try:
        out["objective"] = objective_value(summary, str(cfg.get("objective", "ratio")))
    except ValueError:
        pass
    return out
