"""Quality / speed table of the classical beamformers (``python -m benchmarks.bench_beamforming``).

Scenarios:
* ``iid``: M = N = K = 4, I = 1, every link CN(0, 1), P / sigma^2 = 30 dB (P_t = 1000, sigma^2 = 1),
  256 seeded channels. Reference (this machine, earlier measurements): ZF random phases 33.0, WMMSE random
  phases 34.0, ZF water-filling theta = 1 34.65, AO 41.7 (best of 4 starts, 2500 iterations), phase
  gradient ascent with ZF water-filling 42.95 (best of 8 starts). Targets: ao >= 41.7, rcg >= 42.9, <= 30 ms
  per channel batched.
* ``paper-I1`` / ``paper-I2``: the THz geometric scenario (M = 8, K = 4, N_i = 64, d = 10 m, P_t = 10 W)
  from :func:`ris_thz.channel.sample_channels`, when that module is available.

Columns: mean sum rate (bit/s/Hz) +- 95 % CI (1.96 standard errors), ms per channel (batched wall time /
B; noisy on a shared machine), CPU ms per channel (process CPU time / B, all threads: less sensitive to
other jobs), iterations of the solver's main loop.
"""

from __future__ import annotations

import argparse
import math
import time

import torch

from ris_thz.beamforming import available_solvers, solve
from ris_thz.channel import make_generator, sample_iid_channels

ORDER = ["zf_no_ris", "mrt", "zf", "zf_wf", "rzf", "wmmse", "method1", "method2", "random", "ao", "rcg"]


def _rows(label: str, channels, power: float, solvers, extra: dict | None = None) -> list[dict]:
    rows = []
    for name in solvers:
        opts = (extra or {}).get(name, {})
        try:
            cpu = time.process_time()
            bf = solve(name, channels, power=power, seed=0, **opts)
            cpu = time.process_time() - cpu
        except ValueError as err:  # e.g. ZF with K > M
            rows.append({"scenario": label, "solver": name, "error": str(err).split(";")[0]})
            continue
        r = bf.sum_rate.double()
        ci = 1.96 * r.std(unbiased=True).item() / math.sqrt(r.numel()) if r.numel() > 1 else float("nan")
        rows.append({
            "scenario": label, "solver": name + (f" ({opts})" if opts else ""), "mean": r.mean().item(), "ci": ci,
            "ms": 1e3 * bf.time_per_channel_s, "cpu_ms": 1e3 * cpu / channels.batch_size, "iters": bf.iterations, "restarts": bf.info.get("restarts", 1),
        })
    return rows


def _print(rows: list[dict]) -> None:
    print(f"{'scenario':<10} {'solver':<34} {'sum rate (bit/s/Hz)':>20} {'ms/ch':>8} {'cpu ms':>8} {'iters':>6} {'starts':>6}")
    for row in rows:
        if "error" in row:
            print(f"{row['scenario']:<10} {row['solver']:<34} {'n/a: ' + row['error'][:60]}")
            continue
        print(f"{row['scenario']:<10} {row['solver']:<34} {row['mean']:>12.3f} ± {row['ci']:<5.3f} "
              f"{row['ms']:>8.2f} {row['cpu_ms']:>8.2f} {row['iters']:>6d} {row['restarts']:>6d}")


def iid_rows(channels: int = 256) -> list[dict]:
    ch = sample_iid_channels(channels, antennas=4, users=4, ris_elements=[4], generator=make_generator(2024))
    solvers = [s for s in ORDER if s in available_solvers()]
    extra = {"wmmse": {"phase_init": "random"}, "zf": {"phase_init": "random"}}
    rows = _rows("iid", ch, 1000.0, solvers, extra)
    rows += _rows("iid", ch, 1000.0, ["wmmse", "ao"], {"wmmse": {}, "ao": {"restarts": 1, "screen": 1, "max_iters": 2500}})
    return rows


def paper_rows(channels: int = 32) -> list[dict]:
    try:
        from ris_thz.channel import ScenarioConfig, sample_channels, tx_power_w
    except ImportError:
        print("paper scenario: ris_thz.channel.sample_channels not available, iid only")
        return []
    rows = []
    for hops in (1, 2):
        cfg = ScenarioConfig(num_hops=hops, users=4, antennas=8, ris_elements=64, distance_m=10.0)
        ch = sample_channels(cfg, channels, generator=make_generator(7 + hops))
        rows += _rows(f"paper-I{hops}", ch, tx_power_w(cfg), ORDER)
    return rows


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--channels", type=int, default=256)
    parser.add_argument("--paper-channels", type=int, default=16)
    parser.add_argument("--no-paper", action="store_true")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows = iid_rows(args.channels)
    if not args.no_paper:
        rows += paper_rows(args.paper_channels)
    _print(rows)
    print(f"total {time.perf_counter() - start:.0f} s, torch {torch.__version__}, threads {torch.get_num_threads()}")
    return rows


if __name__ == "__main__":
    main()
