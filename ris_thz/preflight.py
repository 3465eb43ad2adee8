"""Pre-flight: the memory a run will take, estimated from its sizes before anything is allocated.

:func:`check_train_memory` (the env's batched channels and observations, the held-out set, the input
statistics' samples) and :func:`check_evaluate_memory` (the held-out channels, the solvers' batches, the result
rows) refuse a run whose estimate exceeds the machine's memory (RAM + swap, or the GPU's free memory) with one
line naming the key that dominates -- the one whose default value lowers the estimate most -- and the estimate
(``ValueError``, exit code 2). The replay buffer has its own check (:func:`check_replay_memory`).

The estimate is a lower bound of the peak, from the tensor sizes the code allocates (complex64 channels,
float32 features; float64 doubles both) times small constant factors for the intermediates; it is meant to
catch the runs that cannot fit by orders of magnitude (``num_channels=100000000``, ``num_envs=1000000``,
``subcarriers=100000``), not to predict the peak resident size.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from omegaconf import DictConfig

from .runtime import machine_memory

log = logging.getLogger(__name__)

# the value each size key falls back to when it is named as the one to lower (the apps' defaults)
DEFAULTS = {"num_channels": 256, "num_envs": 64, "subcarriers": 1, "users": 4, "antennas": 8, "ris_elements": 64,
            "hop": 2, "batch_size": 256, "budget.eval_channels": 8, "env.norm_samples": 256}
LINEAR = ("num_channels", "num_envs", "subcarriers", "batch_size", "budget.eval_channels", "env.norm_samples")
GIB = 2**30


def channel_entries(K: int, M: int, I: int, N: int) -> int:
    """Complex entries of one channel realisation: H_1 [N, M], H_2.. [N, N], g [K, N], w [K, M]."""
    return K * M + ((N * M + (I - 1) * N * N + K * N) if I else 0)


def observation_size(K: int, M: int, I: int, N: int, env) -> int:
    """Features of the env's flat observation (the layout of :func:`ris_thz.config.observation_features`)."""
    Ns = [N] * I
    prev = 2 * M * K + 2 * sum(Ns) if env.get("observe_prev_action", False) else 0
    if env.get("observation", "full") == "cascaded":
        state = 4 * K * M + sum(2 * K * n + 2 * n * M for n in Ns)
    else:
        state = sum(2 * n * p for n, p in zip(Ns, [M] + Ns[:-1])) + (2 * K * Ns[-1] if I else 0) + 2 * K * M
    return prev + state


def _sizes(cfg: DictConfig, keys: tuple[str, ...]) -> dict[str, int]:
    sc = cfg.scenario
    out = {"users": int(sc.users), "antennas": int(sc.antennas), "ris_elements": int(sc.ris_elements),
           "hop": int(sc.num_hops), "subcarriers": int(sc.get("subcarriers", 1) or 1)}
    for key in keys:
        node, _, leaf = key.rpartition(".")
        value = (cfg[node] if node else cfg).get(leaf)
        out[key] = int(value) if value is not None else DEFAULTS[key]
    return out


def _machine_limit(device: str) -> tuple[int, str] | None:

    memory = machine_memory(str(device))
    if memory is None:
        return None
    available, total = memory
    gpu = str(device).startswith("cuda")
    return (available, "GPU memory free") if gpu else (total, "memory (RAM + swap)")


def _refuse_above(estimate: Callable[[dict], dict[str, float]], sizes: dict[str, int], device: str,
                  what: str, only: tuple[str, ...] | None = None) -> None:
    """ValueError naming the dominating key when the summed ``estimate(sizes)`` exceeds the machine (with
    ``only``: when that key is one of them)."""
    limit = _machine_limit(device)
    if limit is None:
        return
    limit_bytes, where = limit
    if any(v < 0 for v in sizes.values()):  # out of range: validation names it
        return
    try:  # an estimate never fails a run itself
        parts = estimate(sizes)
        total = sum(parts.values())
        if total <= limit_bytes:
            return
        gains = {}
        for key, default in DEFAULTS.items():
            if key in sizes and sizes[key] > default:
                gains[key] = total - sum(estimate({**sizes, key: default}).values())
    except Exception:  # noqa: BLE001
        return
    key = max(gains, key=gains.get) if gains else "num_channels" if "num_channels" in sizes else "num_envs"
    if only is not None and key not in only:
        return
    fit = ""
    if key in LINEAR and gains.get(key, 0) > 0:
        slope = gains[key] / (sizes[key] - DEFAULTS[key])
        base = total - slope * sizes[key]
        most = int((limit_bytes - base) / slope) if slope > 0 else 0
        fit = f" (at most ~{most} fit)" if most >= 1 else ""
    shown = ", ".join(f"{name} ~{value / GIB:.1f} GiB" for name, value in parts.items() if value >= 0.05 * total)
    setting = ", ".join(f"{k}={v}" for k, v in sizes.items())
    raise ValueError(f"{key}: {what} needs ~{total / GIB:.1f} GiB ({shown}; {setting}), more than the "
                     f"{limit_bytes / GIB:.1f} GiB of {where} on this machine; lower {key}{fit}")


def check_train_memory(cfg: DictConfig, only: tuple[str, ...] | None = None) -> None:
    """A training config's env (``num_envs`` x ``subcarriers`` channels and observations), held-out set and
    input-statistics samples against the machine (ValueError naming the dominating key). ``only``: refuse only
    when the dominating key is one of these (the check on the composed config, before the replay buffer's own
    check, which would blame ``agent.buffer_size`` for ``num_envs``)."""
    try:
        sizes = _sizes(cfg, ("num_envs", "budget.eval_channels", "env.norm_samples"))
        if cfg.get("num_envs") is None and cfg.get("mode") == "online":
            sizes["num_envs"] = sizes["budget.eval_channels"]
        env = cfg.env
        item = 8 if env.get("dtype") == "float64" else 4
        obs_copies = {"all": None, "edges": 2}.get(str(env.get("wideband_observation", "center")), 1)
    except Exception:  # noqa: BLE001  (an estimate never fails a run: validation reports bad values)
        return

    def estimate(z: dict) -> dict[str, float]:
        K, M, I, N, S = z["users"], z["antennas"], z["hop"], z["ris_elements"], z["subcarriers"]
        entries = channel_entries(K, M, I, N) * 2 * item  # complex
        obs = observation_size(K, M, I, N, env) * item * (S if obs_copies is None else obs_copies)
        return {"env channels": 3.0 * z["num_envs"] * S * entries,  # channels, cascade, next draw
                "env observations": 4.0 * z["num_envs"] * obs,  # observation, next, normalised, stacked
                "held-out set": 2.0 * z["budget.eval_channels"] * S * entries,
                "input statistics": 2.0 * z["env.norm_samples"] * (S * entries + obs)}

    _refuse_above(estimate, sizes, str(cfg.device), "this training run", only)


def check_evaluate_memory(cfg: DictConfig) -> None:
    """An evaluation's held-out channels (generated at once), the solvers' ``batch_size`` chunks and the result
    rows against the machine (ValueError naming the dominating key)."""
    try:
        sizes = _sizes(cfg, ("num_channels", "batch_size"))
        item = 4
        rows_per_channel = len(list(cfg.schemes)) * max(1, len(list(cfg.distances or [])))
        csi = float(cfg.csi.nmse or 0) > 0 if cfg.get("csi") is not None else False
    except Exception:  # noqa: BLE001
        return

    def estimate(z: dict) -> dict[str, float]:
        K, M, I, N, S = z["users"], z["antennas"], z["hop"], z["ris_elements"], z["subcarriers"]
        entries = channel_entries(K, M, I, N) * 2 * item
        return {"channels": (3.0 if csi else 2.0) * z["num_channels"] * S * entries,
                "solver batches": 4.0 * min(z["batch_size"], z["num_channels"]) * S * entries,
                "result rows": 600.0 * z["num_channels"] * rows_per_channel}

    _refuse_above(estimate, sizes, str(cfg.device), "this evaluation")


# ---- the replay buffer against the machine ----------------------------------------------------------------
def observation_features(cfg: DictConfig) -> tuple[int, int]:
    """(D_s, D_a) of the flat observation and action of an effective training config (the env's layout,
    :class:`~ris_thz.envs.ris_env.RISEnv` specs: real and imaginary parts of every block)."""
    sc, env = cfg.scenario, cfg.env
    M, K, I, N = int(sc.antennas), int(sc.users), int(sc.num_hops), int(sc.ris_elements)
    Ns = [N] * I
    prev = 2 * M * K + 2 * sum(Ns) if env.observe_prev_action else 0
    if env.observation == "cascaded":
        state = 4 * K * M + sum(2 * K * n + 2 * n * M for n in Ns)
    else:
        state = sum(2 * n * p for n, p in zip(Ns, [M] + Ns[:-1])) + (2 * K * Ns[-1] if I else 0) + 2 * K * M
    action = (2 * M * K if env.action_mode == "full" else 0) + 2 * sum(Ns)
    return prev + state, action


def check_replay_memory(cfg: DictConfig) -> None:
    """A replay agent's buffer (``agent.buffer_size`` transitions of observation, next observation, action, reward
    and flags) against the machine: ValueError when a storage tensor cannot be allocated or the transitions the
    run will store exceed the memory there; a warning when they exceed what is free now."""
    if "buffer_size" not in cfg.agent:
        return
    memory = machine_memory(str(cfg.device))
    if memory is None:
        return
    available, total = memory
    obs, action = observation_features(cfg)
    item = 8 if cfg.env.dtype == "float64" else 4
    capacity = int(cfg.agent.buffer_size)
    stored = min(capacity, int(cfg.budget.episodes) * int(cfg.budget.episode_steps) * int(cfg.num_envs))
    env = cfg.env
    if (bool(cfg.agent.get("replay_channel_table", False)) and env.observation == "full"
            and env.channel_process == "static" and env.normalization != "vecnorm"):
        # ris_thz.training.replay.ChannelTableReplay: prev-action heads per transition, channels once per episode
        sc = cfg.scenario
        M, K, I, N = int(sc.antennas), int(sc.users), int(sc.num_hops), int(sc.ris_elements)
        head = 2 * M * K + 2 * N * I if env.observe_prev_action else 0
        rows = -(-capacity // int(cfg.budget.episode_steps)) + 2 * int(cfg.num_envs)
        table = rows * (obs - head) * item
        row = (2 * head + action + 4) * item
        largest = capacity * max(head, action, 1) * item + table
    else:
        row = (2 * obs + action + 3) * item
        largest = capacity * obs * item  # one storage tensor ("observation"), allocated at the first write
    gpu = str(cfg.device).startswith("cuda")
    needed = capacity * row if gpu else max(largest, stored * row)  # CUDA allocates it all at once
    sc = cfg.scenario
    what = (f"~{capacity * row / 2**30:.1f} GiB ({capacity} transitions x {obs} observation features at "
            f"hop={sc.num_hops}, ris_elements={sc.ris_elements}, users={sc.users}, antennas={sc.antennas}, "
            f"env.observation={cfg.env.observation})")
    fix = "lower agent.buffer_size, hop or ris_elements, or use env.observation=cascaded"
    where = "GPU memory free" if gpu else "memory (RAM + swap)"
    limit = available if gpu else total
    if needed > limit:
        raise ValueError(f"agent.buffer_size: the replay buffer takes {what}, more than the {limit / 2**30:.1f} GiB "
                         f"of {where} on this machine; {fix}")
    if not gpu and stored * row > available:
        log.warning("agent.buffer_size: the replay buffer will fill ~%.1f GiB of %s, more than the %.1f GiB free "
                    "now; %s", stored * row / 2**30, what, available / 2**30, fix)
