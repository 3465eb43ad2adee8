"""DDPG (paper Algorithm 1) in the form of torchrl's ``sota-implementations/ddpg``: builders, then one loop.

One env step advances all B batched envs (B frames); after ``budget.init_random_frames`` frames every step
is followed by ``agent.updates_per_batch`` gradient updates on minibatches from the replay buffer.
"""

from __future__ import annotations

import time

import torch
from tensordict import TensorDict
from omegaconf import OmegaConf

from ..agents.config import DDPGConfig
from ..agents.ddpg import make_agent
from ..rundir import STOP  # SIGINT / SIGTERM of a CLI run: stop at the end of this step (ris_thz.training.run)
from ..system import throughput_bps
from .collect import StepCollector
from .guard import check_finite, guard_state
from .replay import REPLAY_KEYS, ChannelTableReplay, make_replay_buffer
from .resume import (carrier_state, env_state, load_carrier, load_env_state, load_replay, load_rng_state,
                     replay_state)
from .registry import AgentSpec, register_agent
from .state import TrainContext



# ---- builders --------------------------------------------------------------------------------------------
def build_ddpg(env, cfg, device: torch.device):
    """Actor, critic, DDPGLoss, target updater, exploration and optimisers for ``env``'s sizes."""
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    action_dim = int(env.action_spec.shape[-1])
    return make_agent(obs_dim, action_dim, OmegaConf.to_object(cfg.agent), OmegaConf.to_object(cfg.network),
                      num_envs=int(env.batch_size[0]), device=device, env=env)


def make_collector(env, policy, *, steps: int, init_random_frames: int) -> StepCollector:
    """One env step of the B envs per iteration (torchrl's ``Collector`` at ``frames_per_batch=B``, its numbers
    without its per-step bookkeeping; :mod:`ris_thz.training.collect`)."""
    B = int(env.batch_size[0])
    return StepCollector(env, policy, total_frames=steps * B, init_random_frames=init_random_frames)


# ---- the loop --------------------------------------------------------------------------------------------
def train_ddpg(ctx: TrainContext) -> dict:
    """Collect one batched step, store it, update; episodes, logging, checkpoints and the time cap."""
    cfg, env, agent, state = ctx.cfg, ctx.env, ctx.learner, ctx.state
    budget, B, T = cfg.budget, int(env.batch_size[0]), int(cfg.budget.episode_steps)
    total, remaining = ctx.total_steps, ctx.total_steps - state.step
    stats = {"train_steps": 0, "train_updates": 0, "seconds": 0.0}
    if remaining <= 0:
        return stats
    t_start = time.perf_counter()
    replay = make_replay_buffer(cfg, env, ctx.device)
    random_frames = int(budget.init_random_frames)
    agent.train(False)  # acting mode before the collector's first policy call (batch norm, B = 1)
    collector = make_collector(env, getattr(agent, "act", agent.policy), steps=remaining,
                               init_random_frames=max(0, random_frames - state.frames))
    if ctx.resume_state is not None:  # continue exactly: the env, the carrier, the replay, the RNG of the stop
        restore_collection(ctx, collector, replay)
    carrier = {}  # the carrier at the end of collection (shutdown() drops it; the last checkpoint needs it)
    ctx.trainer_state = lambda: {"env": env_state(env), "carrier": carrier.get("last") or carrier_state(collector),
                                 "replay": replay_state(replay, float(budget.checkpoint_replay_max_gib)),
                                 "current": None if agent._current is None else agent._current.to_dict()}
    bar = progress_bar(ctx.progress, total, state.step, ctx.label)
    if not state.last_losses:
        state.last_losses = {"loss_actor": float("nan"), "loss_value": float("nan")}
    # config values read once (a DictConfig attribute costs ~10-100 us; several per step added up)
    batch_size, updates = int(cfg.agent.batch_size), int(cfg.agent.updates_per_batch)
    log_interval = int(cfg.logger.log_interval)
    exploration, schedule = agent.exploration, agent.schedule
    table = isinstance(replay, ChannelTableReplay)  # it reads only its keys (collected without grad)
    try:
        for data in collector:  # [B]
            nxt = data.get("next")
            state.step += 1
            state.frames += B
            stats["train_steps"] += 1
            reward = float(nxt.get("reward").mean())
            state.add_reward(reward)
            state.best.update(nxt)
            exploration.step(1)
            if not state.whitened:
                agent.fit_whitening(data.get("observation"))
                state.whitened = True
            data = agent.on_collected(data)  # feasible_actions: projected actions; exact: the current channels
            replay.extend(data if table else data.select(*REPLAY_KEYS).detach())
            if state.frames >= random_frames and len(replay) >= batch_size:
                agent.train(True)
                for _ in range(updates):
                    state.last_losses = agent.update(replay.sample())
                    stats["train_updates"] += 1
                agent.train(False)
            episode_end = state.step % T == 0
            if episode_end:
                state.episode += 1
                schedule.after_episode()
            if state.step % log_interval == 0 or state.step == total:
                elapsed = time.perf_counter() - t_start
                ctx.logger.log(metrics_row(ctx, reward, state.episode_average_reward, state.last_losses, elapsed,
                                           stats, sigma=exploration_sigma(exploration)))
            if episode_end:
                state.end_episode()
            if end_of_step(ctx, bar, t_start, reward=reward, losses=state.last_losses):
                break
    finally:
        carrier["last"] = carrier_state(collector)
        collector.shutdown()
        if bar is not None:
            bar.close()
    stats["seconds"] = time.perf_counter() - t_start
    return stats


def restore_collection(ctx: TrainContext, collector, replay) -> None:
    """A resumed run's env, carrier and replay buffer as checkpointed, then the global RNG (the collector's
    construction reset the env and may have drawn from it)."""
    saved = ctx.resume_state.get("trainer") or {}
    if "env" in saved:
        load_env_state(ctx.env, saved["env"])
        load_carrier(collector, saved["carrier"])
    if saved.get("replay") is not None:
        load_replay(replay, saved["replay"])
    if saved.get("current") is not None:  # actor_gradient=exact: the channels the next actor step optimises
        agent = ctx.learner
        agent._current = TensorDict.from_dict(saved["current"], batch_size=[int(ctx.env.batch_size[0])]).to(ctx.device)
    load_rng_state(ctx.resume_state, ctx.device)


METRIC_FIELDS = [
    "step", "episode", "frames", "updates", "reward", "average_reward", "episode_average_reward",
    "throughput_gbps", "best_reward", "loss_actor", "loss_value", "lr_actor", "lr_critic", "sigma",
    "elapsed_s", "env_steps_per_s", "frames_per_s", "updates_per_s",
]


def metrics_row(ctx: TrainContext, reward: float, episode_average: float, losses: dict, elapsed: float,
                stats: dict, *, sigma: float = float("nan")) -> dict:
    """One ``metrics.csv`` row (:data:`METRIC_FIELDS`) at the current step."""
    state, B = ctx.state, int(ctx.env.batch_size[0])
    lrs = list(ctx.learner.lrs()) + [float("nan")] * 2
    return {
        "step": state.step, "episode": state.episode, "frames": state.frames, "updates": ctx.learner.num_updates,
        "reward": reward, "average_reward": state.reward_sum / state.step, "episode_average_reward": episode_average,
        "throughput_gbps": throughput_bps(reward, float(ctx.cfg.scenario.bandwidth_hz)) / 1e9,
        "best_reward": float(state.best.sum_rate.mean()),
        "loss_actor": float(losses.get("loss_actor", float("nan"))),
        "loss_value": float(losses.get("loss_value", float("nan"))),
        "lr_actor": lrs[0], "lr_critic": lrs[1], "sigma": sigma,
        "elapsed_s": elapsed, "env_steps_per_s": stats["train_steps"] / elapsed,
        "frames_per_s": stats["train_steps"] * B / elapsed, "updates_per_s": stats["train_updates"] / elapsed,
    }


def end_of_step(ctx: TrainContext, bar, t_start: float, *, reward: float | None = None,
                losses: dict | None = None) -> bool:
    """The NaN / inf guard (:func:`check_finite`: ``reward``, ``losses``, gradients; the parameters before every
    checkpoint), then a checkpoint every ``budget.checkpoint_interval`` steps and the progress bar; True once
    the run is past ``budget.max_seconds`` (every trainer calls this after each step)."""
    state = ctx.state
    checkpoint_interval, max_seconds, total = _step_settings(ctx)
    stop = (bool(max_seconds) and time.perf_counter() - t_start > max_seconds) or STOP.requested is not None
    save = state.step % checkpoint_interval == 0
    last = stop or state.step >= total  # the run checkpoints once more after the loop
    check_finite(ctx, reward=reward, losses=losses, parameters=save or last)  # a bad state is never saved
    if save:
        ctx.save()
        guard_state(ctx)["checkpoint_step"] = state.step
    if bar is not None:
        bar.update(1)
        if state.step % 10 == 0:
            bar.set_postfix(avg_reward=f"{state.reward_sum / state.step:.3f}",
                            best=f"{float(state.best.sum_rate.mean()):.3f}")
    return stop


def _step_settings(ctx: TrainContext) -> tuple[int, float, int]:
    """(budget.checkpoint_interval, budget.max_seconds or 0, total steps) of ``ctx``, read from the config once
    per run (kept in ``ctx.extra``)."""
    settings = ctx.extra.get("step_settings")
    if settings is None:
        budget = ctx.cfg.budget
        settings = (int(budget.checkpoint_interval), float(budget.max_seconds or 0.0), ctx.total_steps)
        ctx.extra["step_settings"] = settings
    return settings


def exploration_sigma(module) -> float:
    for name in ("sigma", "eps"):
        if hasattr(module, name):
            return float(getattr(module, name))
    return float("nan")


def progress_bar(enabled: bool, total: int, initial: int, label: str):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, desc=label, unit="step", dynamic_ncols=True, mininterval=0.5)


register_agent(AgentSpec("ddpg", DDPGConfig, build=build_ddpg, train=train_ddpg,
                         description="DDPG (paper Algorithm 1): actor-critic, replay buffer, one-step collector"))
