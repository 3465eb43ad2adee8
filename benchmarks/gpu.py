"""Short GPU timing script (``make bench-gpu``): training throughput on cuda vs cpu, same settings.

    python -m benchmarks.gpu [--num-envs 256 1024 4096] [--steps 200]

Reports env steps/s, frames/s and gradient updates/s of the training loop (agent=ddpg, network=paper, iid
M = N = K = 4, I = 1) for each device. Exits with a message (code 0) when no GPU is visible.
"""

from __future__ import annotations

import argparse
import sys

import torch

from benchmarks.bench_train import measure


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, nargs="+", default=[256, 1024, 4096])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--cpu-max-envs", type=int, default=1024, help="skip larger B on cpu (slow)")
    args = parser.parse_args(argv)
    if not torch.cuda.is_available():
        print("no CUDA GPU visible: nothing to time (run this on a GPU machine with a CUDA build of torch)")
        return []
    print(f"GPU: {torch.cuda.get_device_name(0)}, torch {torch.__version__}")
    rows = []
    for device in ("cuda", "cpu"):
        for b in args.num_envs:
            if device == "cpu" and b > args.cpu_max_envs:
                continue
            r = measure(b, args.steps, device=device)
            rows.append(r)
            print(f"{device:>5} B={b:>5}: {r['frames_per_s']:>10.0f} frames/s  {r['env_steps_per_s']:>8.1f} env steps/s"
                  f"  {r['updates_per_s']:>8.1f} updates/s", flush=True)
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
