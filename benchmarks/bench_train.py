"""Training throughput of the DDPG app: env steps/s, frames/s, gradient updates/s, update-to-data ratio.

    python -m benchmarks.bench_train [--num-envs 64 256] [--steps 300] [--device cpu]

Setting: the iid scenario with M = N = K = 4, I = 1, SNR 30 dB, agent=ddpg (phases mode, ZF-WF precoder),
network=paper widths unless --small. Reference: a published single-env reproduction does ~180 env+update
steps/s on this CPU; the target is >= 20x that in frames/s with batched envs.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import torch
from hydra import compose, initialize_config_dir

from ris_thz.config import CONF_DIR

REFERENCE_STEPS_PER_S = 180.0


def measure(num_envs: int, steps: int, *, device: str = "cpu", updates_per_batch: int = 1, network: str = "paper",
            batch_size: int = 256) -> dict:
    from ris_thz.train import run

    overrides = [
        "scenario=iid", "hop=1", "users=4", "antennas=4", "ris_elements=4", f"num_envs={num_envs}",
        f"network={network}", f"device={device}", "budget=smoke", "budget.episodes=1", f"budget.episode_steps={steps}",
        f"budget.init_random_frames={num_envs * 5}", "budget.eval_refine_steps=1", "budget.eval_channels=4",
        "budget.checkpoint_interval=1000000", "eval_schemes=[]", f"agent.updates_per_batch={updates_per_batch}",
        f"agent.batch_size={batch_size}", f"logger.log_interval={steps}",
    ]
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("train", overrides=overrides)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = run(cfg, tmp, progress=False)
        wall = time.perf_counter() - t0
    t = summary["train"]
    return {
        "num_envs": num_envs, "device": device, "network": network, "updates_per_batch": updates_per_batch,
        "env_steps": t["env_steps"], "frames_per_s": t["frames_per_s"], "env_steps_per_s": t["env_steps_per_s"],
        "updates_per_s": t["updates_per_s"], "update_to_data": updates_per_batch / num_envs,
        "speedup_vs_reference": t["frames_per_s"] / REFERENCE_STEPS_PER_S, "wall_s_incl_setup": wall,
    }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, nargs="+", default=[64, 256])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--updates-per-batch", type=int, default=1)
    parser.add_argument("--small", action="store_true", help="network=small instead of the paper's widths")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = [measure(b, args.steps, device=args.device, updates_per_batch=args.updates_per_batch,
                    network="small" if args.small else "paper") for b in args.num_envs]
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'B':>6} {'frames/s':>10} {'env steps/s':>12} {'updates/s':>10} {'UTD':>8} {'x ref (180/s)':>14}")
        for r in rows:
            print(f"{r['num_envs']:>6} {r['frames_per_s']:>10.0f} {r['env_steps_per_s']:>12.1f} {r['updates_per_s']:>10.1f} "
                  f"{r['update_to_data']:>8.4f} {r['speedup_vs_reference']:>14.1f}")
    return rows


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
