"""Training app: DDPG hybrid beamforming (paper Algorithm 1 and 2) with TorchRL, Hydra and a run directory.

    python -m ris_thz.train hop=2 users=32                      # the defaults of conf/train.yaml
    python -m ris_thz.train agent=ddpg_paper budget=smoke       # the paper's recipe (Table I)
    python -m ris_thz.train mode=online                         # optimise a fixed (evaluation) channel set
    python -m ris_thz.train resume=runs/2025-01-01/12-00-00_x   # continue a killed run
    python -m ris_thz.train -m hop=1,2 users=4,32 budget=smoke  # multirun (hydra/launcher=joblib for parallel)

Every run writes into its Hydra run dir ``runs/<date>/<time>_<overrides>/``: ``config.yaml`` and
``run_info.json``, ``metrics.csv`` (one row every ``logger.log_interval`` env steps), ``checkpoint.pt``
(atomic, every ``budget.checkpoint_interval`` env steps and at the end) and ``summary.json`` (evaluation).

Modes (the result is always labelled with its mode, never mixed):
  * ``heldout`` -> ``ddpg_heldout``: train on fresh channels at every episode, then run the trained policy on a
    held-out seeded channel set (seed ``seed + budget.eval_seed_offset``) for ``budget.eval_refine_steps``
    steps per channel from the initial action and keep the best feasible action (paper IV.C).
  * ``online`` -> ``ddpg_online``: the env serves the evaluation channel set itself (env b <-> channel b,
    ``num_envs`` = ``budget.eval_channels``); the result is the best feasible action reached per channel within
    the training budget (exploration included).
Both are compared against ``eval_schemes`` on the very same channels (``ris_thz.evaluate.run_schemes``).

Step vocabulary: one env step advances all B batched envs (B frames); ``budget.episodes * budget.episode_steps``
env steps in total. Resume restores networks, targets, optimisers, exploration, LR schedule and counters from
``checkpoint.pt``; the replay buffer is not checkpointed (it refills from the resumed policy, up to one minibatch
before updates continue) and the env starts a fresh episode.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from .config import CONF_DIR, HELDOUT_NUM_ENVS, resolve_device
from .envs.config import EnvConfig, resolve_auto
from .rundir import clean_errors, hydra_run_dir, prepare_run_dir, write_json_atomic
from .system import throughput_bps

logging.getLogger("torchrl").setLevel(logging.WARNING)  # its per-buffer INFO lines break the progress bar
log = logging.getLogger(__name__)
AGENT_ENV_KEYS = ("action_mode", "phases_precoder")  # what an agent preset may choose for the env

MODES = ("heldout", "online")
REPLAY_KEYS = ("observation", "action", ("next", "observation"), ("next", "reward"), ("next", "done"),
               ("next", "terminated"))
METRIC_FIELDS = [
    "step", "episode", "frames", "updates", "reward", "average_reward", "episode_average_reward",
    "throughput_gbps", "best_reward", "loss_actor", "loss_value", "lr_actor", "lr_critic", "sigma",
    "elapsed_s", "env_steps_per_s", "frames_per_s", "updates_per_s",
]


# ---- config ----------------------------------------------------------------------------------------------
def effective_config(cfg: DictConfig) -> DictConfig:
    """The config the run actually uses (stored in config.yaml and in checkpoints).

    * ``init`` (top level, optional) -> ``env.init``;
    * ``agent.env_overrides`` (the preset's ``action_mode`` / ``phases_precoder``) fill ``env.*`` keys left at
      ``auto``; an explicit ``env.action_mode=...`` on the command line wins;
    * ``budget.episode_steps`` -> ``env.episode_steps`` (T);
    * ``mode=online`` -> ``num_envs = budget.eval_channels`` (env b serves channel b).
    """
    cfg = copy.deepcopy(cfg)
    OmegaConf.resolve(cfg)  # concrete values: sub-nodes (scenario, env) travel alone into builders
    if cfg.mode not in MODES:
        raise ValueError(f"mode: expected one of {list(MODES)}, got {cfg.mode!r}")
    with open_dict(cfg):
        if cfg.get("init") is not None:
            cfg.env.init = cfg.init
        preset = dict(cfg.agent.env_overrides or {})
        unknown = [key for key in preset if key not in AGENT_ENV_KEYS]
        if unknown:
            raise ValueError(f"agent.env_overrides: only {list(AGENT_ENV_KEYS)} can be set by an agent preset, "
                             f"got {unknown}")
        env = resolve_auto(EnvConfig(**{k: cfg.env[k] for k in AGENT_ENV_KEYS}), users=int(cfg.scenario.users),
                           antennas=int(cfg.scenario.antennas), preset=preset)
        for key in AGENT_ENV_KEYS:  # an explicit env.<key> wins over the agent preset, which wins over auto
            cfg.env[key] = getattr(env, key)
        cfg.env.episode_steps = int(cfg.budget.episode_steps)
        if cfg.mode == "online":
            if cfg.num_envs is not None and int(cfg.num_envs) != int(cfg.budget.eval_channels):
                log.warning("mode=online: num_envs=%s replaced by budget.eval_channels=%s (env b serves "
                            "evaluation channel b)", cfg.num_envs, cfg.budget.eval_channels)
            cfg.num_envs = int(cfg.budget.eval_channels)
        elif cfg.num_envs is None:
            cfg.num_envs = HELDOUT_NUM_ENVS
    b = cfg.budget
    for name in ("episodes", "episode_steps", "eval_channels", "eval_refine_steps", "checkpoint_interval"):
        if int(b[name]) < 1:
            raise ValueError(f"budget.{name}: must be >= 1, got {b[name]}")
    if int(cfg.num_envs) < 1:
        raise ValueError(f"num_envs: must be >= 1, got {cfg.num_envs}")
    if cfg.logger.log_interval < 1:
        raise ValueError(f"logger.log_interval: must be >= 1, got {cfg.logger.log_interval}")
    return cfg


def structured_config(container: dict) -> DictConfig:
    """A stored (resolved) training config back under the TrainConfig schema (typed nodes, typo checks)."""
    from .config import TrainConfig

    return OmegaConf.merge(OmegaConf.structured(TrainConfig), container)


def heldout_channels(cfg: DictConfig, device: torch.device):
    """The seeded evaluation channel set (a stream distinct from training: seed + budget.eval_seed_offset)."""
    from .channel import make_generator, sample_channels
    from .evaluate import scenario_from_cfg

    scenario = scenario_from_cfg(cfg.scenario)
    seed = int(cfg.seed) + int(cfg.budget.eval_seed_offset)
    gen = make_generator(seed, device)
    return sample_channels(scenario, int(cfg.budget.eval_channels), generator=gen, device=device), seed


# ---- the training run ------------------------------------------------------------------------------------
def run(cfg: DictConfig, out_dir: str | Path, *, progress: bool = True) -> dict[str, Any]:
    """Train, checkpoint, evaluate; returns the summary dict (also written to ``summary.json``)."""
    from .agents.ddpg import make_agent
    from .agents.networks import fit_whitening
    from .agents.policy import BestTracker, build_env
    from .checkpoint import CHECKPOINT_NAME, load_checkpoint, save_checkpoint
    from .logger import MetricsLogger

    resume_state = None
    if cfg.get("resume"):
        resume_state = load_checkpoint(cfg.resume)
        saved = structured_config(resume_state["config"])
        with open_dict(saved):
            saved.resume = cfg.resume
        cfg = saved  # a resumed run continues with the config it started with
        out_dir = Path(cfg.resume) if Path(cfg.resume).is_dir() else Path(cfg.resume).parent
    else:
        cfg = effective_config(cfg)
    device = resolve_device(cfg.device)
    if int(cfg.budget.get("num_threads", 0)) > 0:
        torch.set_num_threads(int(cfg.budget.num_threads))
    torch.manual_seed(int(cfg.seed))
    out = prepare_run_dir(out_dir, cfg)
    label = f"ddpg_{cfg.mode}"
    budget, agent_cfg = cfg.budget, OmegaConf.to_object(cfg.agent)
    net_cfg = OmegaConf.to_object(cfg.network)

    eval_set, eval_seed = heldout_channels(cfg, device)
    if cfg.mode == "online":
        env = build_env(cfg, batch_size=int(cfg.num_envs), device=device, channels=eval_set)
    else:
        env = build_env(cfg, batch_size=int(cfg.num_envs), device=device)
    env.set_seed(int(cfg.seed))
    B = int(env.batch_size[0])
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    action_dim = int(env.action_spec.shape[-1])
    agent = make_agent(obs_dim, action_dim, agent_cfg, net_cfg, num_envs=B, device=device)

    total_steps = int(budget.episodes) * int(budget.episode_steps)
    step = episode = frames = 0
    reward_sum = 0.0  # for the paper's running average (eq. Prob:Stepsize1) over all env steps
    best = BestTracker.empty(B, device)
    whitened = False
    if resume_state is not None:
        agent.load_state_dict(resume_state["agent"])
        for opt_lrs, opt in zip(resume_state["lrs"], agent.schedule.optimizers):
            for g in opt.param_groups:
                g["lr"] = opt_lrs
        c = resume_state["counters"]
        step, episode, frames, reward_sum = int(c["step"]), int(c["episode"]), int(c["frames"]), float(c["reward_sum"])
        best = BestTracker.from_state(resume_state["best"])
        torch.set_rng_state(resume_state["torch_rng"])
        whitened = True

    def save(path: Path) -> None:
        save_checkpoint(path, {
            "config": OmegaConf.to_container(cfg, resolve=True), "obs_dim": obs_dim, "action_dim": action_dim,
            "agent": agent.state_dict(), "lrs": agent.schedule.lrs(),
            "counters": {"step": step, "episode": episode, "frames": frames, "reward_sum": reward_sum},
            "best": best.state_dict(), "torch_rng": torch.get_rng_state(),
            "norm_stats": getattr(env, "norm_stats", None),
        })

    logger = MetricsLogger(out, METRIC_FIELDS, backend=cfg.logger.backend, project=cfg.logger.project,
                           mode=cfg.logger.mode, run_name=out.name,
                           config=OmegaConf.to_container(cfg, resolve=True),
                           resume_step=step if resume_state is not None else None)
    try:
        remaining = total_steps - step
        t_start = time.perf_counter()
        train_steps = train_updates = 0
        if remaining > 0:
            replay = TensorDictReplayBuffer(storage=LazyTensorStorage(int(agent_cfg.buffer_size), device=device),
                                            batch_size=int(agent_cfg.batch_size))
            random_frames = 0 if resume_state is not None else int(budget.init_random_frames)
            agent.train(False)  # acting mode before the collector's first policy call (batch norm, B = 1)
            collector = Collector(env, agent.policy, frames_per_batch=B, total_frames=remaining * B,
                                  init_random_frames=random_frames, device=device,
                                  auto_register_policy_transforms=False)
            bar = _progress(progress, total_steps, step, label)
            last = {"loss_actor": float("nan"), "loss_value": float("nan")}
            ep_sum, ep_steps = 0.0, 0
            agent.train(False)
            try:
                for data in collector:
                    data = data.reshape(-1)
                    nxt = data.get("next")
                    step += 1
                    frames += B
                    train_steps += 1
                    r = float(nxt.get("reward").mean())
                    reward_sum += r
                    ep_sum += r
                    ep_steps += 1
                    best.update(nxt)
                    agent.exploration.step(1)
                    if not whitened:
                        fit_whitening(agent.actor, agent.critic, data.get("observation"))
                        whitened = True
                    replay.extend(data.select(*REPLAY_KEYS).detach())
                    if frames >= random_frames and len(replay) >= int(agent_cfg.batch_size):
                        agent.train(True)
                        for _ in range(int(agent_cfg.updates_per_batch)):
                            last = agent.update(replay.sample())
                            train_updates += 1
                        agent.train(False)
                    if step % int(budget.episode_steps) == 0:
                        episode += 1
                        agent.schedule.after_episode()
                    if step % int(cfg.logger.log_interval) == 0 or step == total_steps:
                        elapsed = time.perf_counter() - t_start
                        lr_a, lr_c = agent.schedule.lrs()
                        logger.log({
                            "step": step, "episode": episode, "frames": frames, "updates": agent.num_updates,
                            "reward": r, "average_reward": reward_sum / step,
                            "episode_average_reward": ep_sum / max(ep_steps, 1),
                            "throughput_gbps": throughput_bps(r, float(cfg.scenario.bandwidth_hz)) / 1e9,
                            "best_reward": float(best.sum_rate.mean()),
                            "loss_actor": float(last["loss_actor"]), "loss_value": float(last["loss_value"]),
                            "lr_actor": lr_a, "lr_critic": lr_c, "sigma": _sigma(agent.exploration),
                            "elapsed_s": elapsed, "env_steps_per_s": train_steps / elapsed,
                            "frames_per_s": train_steps * B / elapsed, "updates_per_s": train_updates / elapsed,
                        })
                    if step % int(budget.episode_steps) == 0:
                        ep_sum, ep_steps = 0.0, 0
                    if step % int(budget.checkpoint_interval) == 0:
                        save(out / CHECKPOINT_NAME)
                    if bar is not None:
                        bar.update(1)
                        if step % 10 == 0:
                            bar.set_postfix(avg_reward=f"{reward_sum / step:.3f}", best=f"{float(best.sum_rate.mean()):.3f}")
                    if budget.get("max_seconds") and time.perf_counter() - t_start > float(budget.max_seconds):
                        break
            finally:
                collector.shutdown()
                if bar is not None:
                    bar.close()
        train_seconds = time.perf_counter() - t_start
        save(out / CHECKPOINT_NAME)

        summary = _evaluate(cfg, out, label, eval_set, eval_seed, best, device, best_tries=step)
        summary["train"] = {
            "env_steps": step, "frames": frames, "episodes": episode, "updates": agent.num_updates,
            "seconds_this_session": train_seconds,
            "env_steps_per_s": train_steps / train_seconds if train_seconds > 0 else None,
            "frames_per_s": train_steps * B / train_seconds if train_seconds > 0 else None,
            "updates_per_s": train_updates / train_seconds if train_seconds > 0 else None,
            "average_reward": reward_sum / step if step else None,
        }
        write_json_atomic(out / "summary.json", summary)
        logger.log_summary({f"{label}_mean_sum_rate": summary["schemes"][label]["mean_sum_rate"],
                            "ratio_to_best_classical": summary.get("ratio_to_best_classical") or float("nan")})
    finally:
        logger.close()
    if progress:
        print(format_summary(summary, out))
    return summary


def _evaluate(cfg, out: Path, label: str, eval_set, eval_seed: int, best, device, best_tries: int = 0) -> dict:
    """Classical schemes and DDPG on the same channels -> per-scheme mean sum rate / throughput and the ratio."""
    from .agents.policy import evaluate_policy
    from .evaluate import run_schemes, scenario_from_cfg, scheme_rows, summarize
    from .channel import tx_power_w

    scenario = scenario_from_cfg(cfg.scenario)
    bw = float(scenario.bandwidth_hz)
    rows, skipped = [], {}
    for scheme in cfg.eval_schemes or []:
        try:
            rows += run_schemes(eval_set, [scheme], power=tx_power_w(scenario), bandwidth_hz=bw, seed=eval_seed)
        except ValueError as err:  # e.g. ZF with K > M: report and go on with the other schemes
            skipped[scheme] = str(err)
    t0 = time.perf_counter()
    if cfg.mode == "online":
        rate = best.sum_rate.cpu()
    else:
        rate, _, _ = evaluate_policy(out, eval_set, refine_steps=int(cfg.budget.eval_refine_steps), device=device)
    ms = 1e3 * (time.perf_counter() - t0) / eval_set.batch_size
    # Honest reference for a best-of-T result: as many uniform random phase draws as DDPG had actions.
    tries = int(cfg.budget.eval_refine_steps) if cfg.mode == "heldout" else int(best_tries)
    if eval_set.num_hops > 0 and tries > 0:
        from .agents.policy import random_search
        from .channel import make_generator

        t1 = time.perf_counter()
        rs = random_search(eval_set, tries, power=tx_power_w(scenario), generator=make_generator(eval_seed + 1, device))
        ms_rs = 1e3 * (time.perf_counter() - t1) / eval_set.batch_size
        rows += scheme_rows(f"random_search_{tries}", rs, bandwidth_hz=bw, solve_time_ms=ms_rs)
    rows += scheme_rows(label, rate, bandwidth_hz=bw, solve_time_ms=ms)
    schemes = {s["scheme"]: {k: v for k, v in s.items() if k not in ("scheme", "distance_m")} for s in summarize(rows)}
    classical = {k: v for k, v in schemes.items() if k != label and not k.startswith("random_search")}
    summary: dict[str, Any] = {"mode": cfg.mode, "label": label, "eval_channels": eval_set.batch_size,
                               "eval_seed": eval_seed, "eval_refine_steps": int(cfg.budget.eval_refine_steps),
                               "schemes": schemes, "skipped_schemes": skipped}
    if classical:
        best_name = max(classical, key=lambda k: classical[k]["mean_sum_rate"])
        ddpg = schemes[label]["mean_sum_rate"]
        summary["best_classical"] = best_name
        summary["ratio_to_best_classical"] = ddpg / classical[best_name]["mean_sum_rate"]
        summary["ratio_to"] = {k: ddpg / v["mean_sum_rate"] for k, v in classical.items() if v["mean_sum_rate"] > 0}
    rs = [k for k in schemes if k.startswith("random_search")]
    if rs:
        summary["ratio_to_random_search"] = schemes[label]["mean_sum_rate"] / schemes[rs[0]]["mean_sum_rate"]
    # The learned mapping itself: the deterministic actor's first action from the initial action (no noise, no
    # best-of-T), next to one uniform random phase draw with the same closed-form precoder.
    single, _, _ = evaluate_policy(out, eval_set, refine_steps=1, device=device, noise_sigma=0.0)
    entry: dict[str, Any] = {"mean_sum_rate": float(single.double().mean())}
    if eval_set.num_hops > 0:
        from .agents.policy import random_search
        from .channel import make_generator

        rs1 = random_search(eval_set, 1, power=tx_power_w(scenario), generator=make_generator(eval_seed + 2, device))
        entry["random_phases_mean_sum_rate"] = float(rs1.double().mean())
    if classical:
        entry["ratio_to"] = {k: entry["mean_sum_rate"] / v["mean_sum_rate"] for k, v in classical.items()
                             if v["mean_sum_rate"] > 0}
    summary["policy_single_action"] = entry
    return summary


def format_summary(summary: dict, out: Path) -> str:
    label = summary["label"]
    lines = [f"\n{'scheme':<16} {'sum rate [bit/s/Hz]':>22} {'throughput [Gbps]':>18}", "-" * 58]
    for name, s in summary["schemes"].items():
        mark = " <-" if name == label else ""
        lines.append(f"{name:<16} {s['mean_sum_rate']:>13.3f} ± {s['ci95_sum_rate']:<6.3f} "
                     f"{s['mean_throughput_gbps']:>18.3f}{mark}")
    single = summary.get("policy_single_action")
    if single:
        extra = (f" (one random phase draw: {single['random_phases_mean_sum_rate']:.3f})"
                 if "random_phases_mean_sum_rate" in single else "")
        lines.append(f"{'policy, 1 action':<16} {single['mean_sum_rate']:>13.3f}   deterministic, no search{extra}")
    if "ratio_to_best_classical" in summary:
        lines.append(f"\n{label} / {summary['best_classical']} (best classical) = {summary['ratio_to_best_classical']:.3f}")
    t = summary.get("train", {})
    if t.get("env_steps_per_s"):
        lines.append(f"trained {t['env_steps']} env steps ({t['frames']} frames, {t['updates']} updates); "
                     f"{t['frames_per_s']:.0f} frames/s, {t['updates_per_s']:.1f} updates/s this session")
    for name, why in summary.get("skipped_schemes", {}).items():
        lines.append(f"skipped {name}: {why}")
    lines.append(f"run dir: {out}")
    return "\n".join(lines)


def _sigma(module) -> float:
    for name in ("sigma", "eps"):
        if hasattr(module, name):
            return float(getattr(module, name))
    return float("nan")


def _progress(enabled: bool, total: int, initial: int, label: str):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, desc=label, unit="step", dynamic_ncols=True, mininterval=0.5)


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="train")
@clean_errors
def main(cfg: DictConfig) -> None:
    out_dir = cfg.out_dir or hydra_run_dir()
    run(cfg, out_dir)


if __name__ == "__main__":
    main()
