"""Environment throughput: env steps/s of the full transform stack under a uniform random policy.

    .venv/bin/python benchmarks/bench_env.py [--quick]

One "env step" is one system (one of the B batched envs) advancing by one step, so steps/s = B x
batched-steps/s. Channels are sampled only at reset (``static`` process), so the scenario barely matters;
the iid scenario is used. Normalisation statistics are estimated once (not timed).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field

import torch

from ris_thz.channel.config import ScenarioConfig
from ris_thz.envs import EnvConfig, make_env

CASES = [  # (M, K, N_i, I)
    (8, 4, 64, 2),
    (8, 32, 128, 2),
]
BATCHES = (1, 64, 1024)


@dataclass
class _Cfg:
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    seed: int = 0
    device: str = "cpu"
    num_envs: int = 1


def steps_per_second(M: int, K: int, N: int, I: int, B: int, observation: str = "full",
                     budget_s: float = 1.5, layout: str = "blocks", device: str = "cpu") -> tuple[float, int]:
    cfg = _Cfg(
        scenario=ScenarioConfig(kind="iid", num_hops=I, users=K, antennas=M, ris_elements=N),
        env=EnvConfig(episode_steps=10_000, init="random", observation=observation, norm_samples=64,
                      layout=layout),
        device=device,
    )
    env = make_env(cfg, batch_size=B, device=device)
    gen = torch.Generator().manual_seed(0)
    shape = env.action_spec.shape
    actions = [(2 * torch.rand(shape, generator=gen) - 1).to(device) for _ in range(8)]
    td = env.reset()
    with torch.no_grad():
        for i in range(3):  # warm-up
            td = env.step_and_maybe_reset(td.set("action", actions[i % 8]))[1]
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < budget_s:
            td = env.step_and_maybe_reset(td.set("action", actions[n % 8]))[1]
            n += 1
        if str(device).startswith("cuda"):
            torch.cuda.synchronize()  # the queued kernels belong to the timed steps
        dt = time.perf_counter() - t0
    return n * B / dt, td["observation"].shape[-1]


def write_floor(B: int, features: int, dynamic: int, budget_s: float = 1.0) -> float:
    """Seconds per step of writing the observation alone: ``torch.cat`` of a [B, dynamic] and a
    [B, features - dynamic] float32 block (prev action | cached channel features) into a fresh [B, features]
    tensor, as :class:`ris_thz.envs.transforms.FlatObservation` does every step. The floor of any env step that
    hands out a new flat observation."""
    from ris_thz.runtime import reuse_large_allocations

    reuse_large_allocations()  # as make_env does for this size: the floor is measured with the same heap reuse
    head, tail = torch.randn(B, dynamic), torch.randn(B, features - dynamic)
    torch.cat([head, tail], -1)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < budget_s:
        torch.cat([head, tail], -1)
        n += 1
    return (time.perf_counter() - t0) / n


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter timing windows")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch intra-op threads (1: the env shares the CPU with a learner)")
    parser.add_argument("--headline-only", action="store_true", help="only the target case (M=8 K=4 N=64 I=2 full "
                        "B=1024): one line 'steps/s', for the glibc-default twin run in a subprocess")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    budget = 0.4 if args.quick else 1.0
    if args.headline_only:
        sps, features = steps_per_second(8, 4, 64, 2, 1024, 'full', 2 * budget)
        floor = write_floor(1024, features, 2 * (8 * 4 + 2 * 64), budget)  # prev F and theta_1, theta_2
        print(f"{sps:.0f} {floor * 1e3:.2f}")
        return
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, device cpu (make_env keeps a per-step "
          f"observation above 32 MiB in the heap, ris_thz.runtime; RIS_THZ_MALLOPT=0 opts out)")
    print(f"{'M':>3} {'K':>3} {'N_i':>4} {'I':>2} {'obs':>9} {'D_s':>7} {'B':>5} {'env steps/s':>12}")
    for M, K, N, I in CASES:
        for observation in ("full", "cascaded"):
            for B in BATCHES:
                sps, ds = steps_per_second(M, K, N, I, B, observation, budget)
                print(f"{M:>3} {K:>3} {N:>4} {I:>2} {observation:>9} {ds:>7} {B:>5} {sps:>12,.0f}", flush=True)
    # The same target case with glibc's default allocator settings, in a fresh process (mallopt cannot be undone)
    # and the same thread count: the ratio is what reusing large allocations buys.
    for threads in sorted({args.threads, 2}):
        rows = []
        for opt in ("1", "0"):
            cmd = [sys.executable, "-m", "benchmarks.bench_env", "--headline-only", "--threads", str(threads)]
            cmd += ["--quick"] if args.quick else []
            out = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "RIS_THZ_MALLOPT": opt},
                                 check=True, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
            rows.append([float(v) for v in out.stdout.strip().splitlines()[-1].split()])
        (sps, floor_ms), (sps_default, _) = rows
        print(f"M=8 K=4 N_i=64 I=2 full B=1024, {threads} thread(s): {sps:,.0f} env steps/s with large "
              f"allocations reused, {sps_default:,.0f} with glibc defaults ({sps / sps_default:.2f}x); "
              f"writing the observation alone takes {floor_ms:.1f} ms of the {1024e3 / sps:.1f} ms step "
              f"(at most {1024e3 / floor_ms:,.0f} env steps/s)", flush=True)
    print(f"target: >= 50,000 env steps/s at B=1024 for (M=8, K=4, N_i=64, I=2, full) at 2 threads; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
