"""The short prepared GPU script (``make bench-gpu``): what issue 15 asks to time on a CUDA card, in one run.

    python -m benchmarks.gpu [--device cuda] [--quick]

Four tables, each for ``--device`` (default cuda) and, where cheap, cpu beside it:

1. env steps/s of the full stack (``M=8, K=4, N_i=64, I=2``, observation ``full``) at B = 4096 / 16384
   (:func:`benchmarks.bench_env.steps_per_second`);
2. ``ao`` ms per channel at B = 1024 (``paper_aperture``, I = 2, K = 4, N_i = 64, d = 10 m; wall time of one
   batched :func:`ris_thz.beamforming.solve`, synchronised);
3. a short ``device=cuda`` training run of the default agent (``agent=ddpg``, iid M = N = K = 4) at 256 / 1024 envs:
   frames/s and gradient updates/s (:func:`benchmarks.bench_train.measure`);
4. the learners' held-out inference: the single action (env reset + one forward pass + the env's precoder and
   rate) of ``agent=sumrate network=gnn`` on S2 channels (``paper_aperture``, I = 1, K = 4), ms per channel at
   B = 1024 (an untrained network: the time does not depend on the weights).

Without a visible GPU and ``--device cuda`` it prints one line and exits 0. ``--device cpu --quick`` runs every
table at tiny sizes (the test suite's check that the script works; the numbers then mean nothing).
"""

from __future__ import annotations

import argparse
import sys
import time

import torch

from benchmarks.bench_train import measure


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def env_rows(device: str, batches: list[int], budget_s: float) -> list[dict]:
    from benchmarks.bench_env import steps_per_second

    return [{"table": "env", "device": device, "B": b,
             "env_steps_per_s": steps_per_second(8, 4, 64, 2, b, "full", budget_s, device=device)[0]}
            for b in batches]


def compose_train(overrides: list[str]):
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("train", overrides=overrides)


def ao_rows(device: str, channels: int, options: dict) -> list[dict]:
    from ris_thz.beamforming import solve
    from ris_thz.channel import as_scenario_config, make_generator, sample_channels, tx_power_w

    cfg = compose_train(["scenario=paper_aperture", "hop=2", "users=4", "ris_elements=64", "distance=10"])
    sc = as_scenario_config(cfg.scenario)
    ch = sample_channels(sc, channels, generator=make_generator(7, torch.device("cpu"))).to(device)
    solve("ao", ch[:2], power=tx_power_w(sc), seed=0, **options)  # warm-up (kernels, allocator)
    _sync(device)
    t0 = time.perf_counter()
    out = solve("ao", ch, power=tx_power_w(sc), seed=0, **options)
    _sync(device)
    wall = time.perf_counter() - t0
    return [{"table": "ao", "device": device, "B": channels, "ms_per_channel": 1e3 * wall / channels,
             "mean_sum_rate": float(out.sum_rate.mean())}]


def train_rows(device: str, num_envs: list[int], steps: int, batch_size: int | None = None) -> list[dict]:
    return [dict(measure(b, steps, device=device, network=None, batch_size=batch_size), table="train")
            for b in num_envs]


def learner_rows(device: str, channels: int, repeats: int = 3) -> list[dict]:
    from ris_thz.evaluation import heldout_set
    from ris_thz.evaluation.policy import run_policy
    from ris_thz.training.policy import policy_env
    from ris_thz.training.registry import get_agent

    from ris_thz.config import effective_config

    cfg = effective_config(compose_train(["agent=sumrate", "network=gnn", "scenario=paper_aperture", "hop=1",
                                          "distance=10", f"budget.eval_channels={channels}", f"device={device}"]))
    chans, _ = heldout_set(cfg, torch.device(device))
    env = policy_env(cfg, chans, steps=1, device=device, stats=None)
    actor = get_agent(cfg.agent.algorithm).build(env, cfg, torch.device(device)).actor
    with torch.no_grad():
        run_policy(env, actor, 1)  # warm-up
        times = []
        for _ in range(repeats):
            _sync(device)
            t0 = time.perf_counter()
            best = run_policy(env, actor, 1)
            _sync(device)
            times.append(time.perf_counter() - t0)
    return [{"table": "learner", "device": device, "B": channels, "ms_per_channel": 1e3 * min(times) / channels,
             "mean_sum_rate": float(best.sum_rate.mean())}]


def _print(row: dict) -> None:
    keys = {"env": ("env_steps_per_s", "env steps/s"), "ao": ("ms_per_channel", "ao ms/channel"),
            "learner": ("ms_per_channel", "sumrate-GNN single action ms/channel")}
    if row["table"] == "train":
        print(f"train {row['device']:>5} B={row['num_envs']:>6}: {row['frames_per_s']:>10.0f} frames/s "
              f"{row['updates_per_s']:>8.1f} updates/s (UTD {row['update_to_data']:.4f})", flush=True)
        return
    key, label = keys[row["table"]]
    print(f"{row['table']:>7} {row['device']:>5} B={row['B']:>6}: {row[key]:>12.3f} {label}", flush=True)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--quick", action="store_true", help="tiny sizes (a check that the script runs)")
    parser.add_argument("--no-cpu", action="store_true", help="skip the cpu rows beside the device's")
    args = parser.parse_args(argv)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print("no CUDA GPU visible: nothing to time (run this on a GPU machine with a CUDA build of torch)")
        return []
    if args.device.startswith("cuda"):
        print(f"GPU: {torch.cuda.get_device_name(0)}, torch {torch.__version__}")
    q = args.quick
    env_b, ao_b, train_b, learn_b = ([8], 4, [4], 4) if q else ([4096, 16384], 1024, [256, 1024], 1024)
    ao_opts = {"restarts": 1, "max_iters": 3} if q else {}
    devices = [args.device] + ([] if args.no_cpu or args.device == "cpu" else ["cpu"])
    rows = []
    for device in devices:
        cpu_side = device == "cpu" and device != args.device  # the cpu rows beside a GPU's: the small sizes only
        for row in (env_rows(device, env_b[:1] if cpu_side else env_b, 0.2 if q else 1.5)
                    + ao_rows(device, 64 if cpu_side and not q else ao_b, ao_opts)
                    + train_rows(device, train_b[:1], 10 if q else 200, batch_size=4 if q else None)
                    + learner_rows(device, learn_b)):
            _print(row)
            rows.append(row)
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
