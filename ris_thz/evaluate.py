"""Evaluation app: every scheme on the same seeded held-out channel set.

    python -m ris_thz.evaluate scenario=paper hop=1 users=4 schemes=[zf_no_ris,method2,ao,rcg] num_channels=256
    python -m ris_thz.evaluate distances=[2,5,10,15,20]          # a distance sweep in one run

Writes ``results.csv`` (one row per scheme x channel x distance) and ``summary.json`` (per scheme and distance:
mean / std / 95 % CI of sum rate and throughput, mean solve time) into the run dir, and prints a table.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from .channel import Channels, make_generator, sample_channels, tx_power_w
from .channel.config import ScenarioConfig, as_scenario_config
from .config import CONF_DIR, resolve_device
from .system import throughput_bps
from .rundir import atomic_path, clean_errors, hydra_run_dir, prepare_run_dir, write_json_atomic

RESULT_FIELDS = ["distance_m", "scheme", "channel", "sum_rate", "throughput_gbps", "solve_time_ms"]


def scenario_from_cfg(cfg: DictConfig | ScenarioConfig, **changes: Any) -> ScenarioConfig:
    """The scenario as a plain dataclass (interpolations resolved), with optional field changes."""
    scenario = as_scenario_config(cfg)
    return dataclasses.replace(scenario, **changes) if changes else scenario


def ci95(values: Sequence[float]) -> float:
    """Half-width of the normal-approximation 95 % confidence interval of the mean."""
    n = len(values)
    if n < 2:
        return 0.0
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / (n - 1)
    return 1.96 * math.sqrt(var / n)


def run_schemes(
    channels: Channels,
    schemes: Sequence[str],
    *,
    power: float,
    bandwidth_hz: float = 12e9,
    solver_options: dict[str, dict] | None = None,
    seed: int = 0,
    distance_m: float | None = None,
    batch_size: int | None = None,
) -> list[dict]:
    """Solve every scheme on ``channels`` and return one row per scheme x channel."""
    from .beamforming import solve

    solver_options = solver_options or {}
    rows: list[dict] = []
    B = channels.batch_size
    chunk = batch_size or B
    for scheme in schemes:
        options = dict(solver_options.get(scheme, {}))
        rates, elapsed = [], 0.0
        for start in range(0, B, chunk):
            part = channels[start : start + chunk]
            generator = make_generator(seed + start, part.device)
            t0 = time.perf_counter()
            result = solve(scheme, part, power=power, generator=generator, **options)
            if part.device.type == "cuda":
                torch.cuda.synchronize(part.device)
            elapsed += time.perf_counter() - t0
            rates.append(result.sum_rate.detach().double().cpu())
        rows += scheme_rows(scheme, torch.cat(rates), bandwidth_hz=bandwidth_hz, solve_time_ms=1e3 * elapsed / B,
                            distance_m=distance_m)
    return rows


def scheme_rows(scheme: str, rate: torch.Tensor, *, bandwidth_hz: float, solve_time_ms: float,
                distance_m: float | None = None) -> list[dict]:
    """One results.csv row per channel from a [B] sum-rate tensor (throughput = bandwidth x sum rate)."""
    rate = rate.detach().double().cpu()
    gbps = (throughput_bps(rate, bandwidth_hz) / 1e9).tolist()
    return [{"distance_m": distance_m, "scheme": scheme, "channel": b, "sum_rate": r, "throughput_gbps": t,
             "solve_time_ms": solve_time_ms} for b, (r, t) in enumerate(zip(rate.tolist(), gbps))]


def summarize(rows: Sequence[dict]) -> list[dict]:
    """Per (distance, scheme): n, mean / std / 95 % CI of sum rate and throughput, mean solve time."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["distance_m"], row["scheme"])].append(row)
    out = []
    for (distance, scheme), group in groups.items():
        rates = [r["sum_rate"] for r in group]
        thr = [r["throughput_gbps"] for r in group]
        n = len(rates)
        mean = sum(rates) / n
        std = math.sqrt(sum((v - mean) ** 2 for v in rates) / max(n - 1, 1))
        out.append(
            {
                "distance_m": distance,
                "scheme": scheme,
                "n": n,
                "mean_sum_rate": mean,
                "std_sum_rate": std,
                "ci95_sum_rate": ci95(rates),
                "mean_throughput_gbps": sum(thr) / n,
                "ci95_throughput_gbps": ci95(thr),
                "mean_solve_time_ms": sum(r["solve_time_ms"] for r in group) / n,
            }
        )
    return out


def format_table(summary: Sequence[dict]) -> str:
    head = f"{'d [m]':>7} {'scheme':<16} {'sum rate [bit/s/Hz]':>22} {'throughput [Gbps]':>20} {'ms/channel':>11}"
    lines = [head, "-" * len(head)]
    for s in summary:
        d = "-" if s["distance_m"] is None else f"{s['distance_m']:.1f}"
        lines.append(
            f"{d:>7} {s['scheme']:<16} {s['mean_sum_rate']:>13.3f} ± {s['ci95_sum_rate']:<6.3f}"
            f" {s['mean_throughput_gbps']:>12.3f} ± {s['ci95_throughput_gbps']:<6.3f} {s['mean_solve_time_ms']:>10.2f}"
        )
    return "\n".join(lines)


def write_results_csv(path: str | Path, rows: Sequence[dict]) -> None:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=RESULT_FIELDS)
        writer.writeheader()
        writer.writerows(rows)


def held_out_channels(scenario: ScenarioConfig, num_channels: int, seed: int, device) -> Channels:
    """The seeded evaluation set: the same seed gives the same channels for every scheme and run."""
    return sample_channels(scenario, num_channels, generator=make_generator(seed, device), device=device)


def evaluate(cfg: DictConfig, out_dir: str | Path) -> dict:
    """Run the evaluation described by an :class:`EvaluateConfig` and write its files into ``out_dir``."""
    if cfg.num_channels <= 0:
        raise ValueError(f"num_channels: must be >= 1, got {cfg.num_channels}")
    if not cfg.schemes:
        raise ValueError("schemes: give at least one scheme, e.g. schemes=[zf_no_ris,ao]")
    device = resolve_device(cfg.device)
    out = prepare_run_dir(out_dir, cfg)
    base = scenario_from_cfg(cfg.scenario)
    distances = list(cfg.distances) or [base.distance_m]
    solver_options = OmegaConf.to_container(cfg.solver_options, resolve=True) if cfg.solver_options else {}
    rows: list[dict] = []
    for d in distances:
        scenario = scenario_from_cfg(base, distance_m=float(d))
        channels = held_out_channels(scenario, cfg.num_channels, cfg.seed, device)
        classical = [s for s in cfg.schemes if s != "ddpg"]
        rows += run_schemes(
            channels, classical, power=tx_power_w(scenario), bandwidth_hz=scenario.bandwidth_hz,
            solver_options=solver_options, seed=cfg.seed, distance_m=float(d), batch_size=cfg.batch_size,
        )
        if "ddpg" in cfg.schemes:
            rows += ddpg_rows(cfg, channels, scenario, float(d))
    summary = summarize(rows)
    write_results_csv(out / "results.csv", rows)
    write_json_atomic(out / "summary.json", {"summary": summary, "num_channels": cfg.num_channels,
                                             "seed": cfg.seed, "scenario": dataclasses.asdict(base)})
    print(format_table(summary))
    print(f"\nresults: {out / 'results.csv'}\nsummary: {out / 'summary.json'}")
    return {"summary": summary, "rows": rows, "out_dir": str(out)}


def ddpg_rows(cfg: DictConfig, channels: Channels, scenario: ScenarioConfig, distance_m: float) -> list[dict]:
    """Rows for the trained policy (a training run dir or checkpoint in ``checkpoint=``), held-out mode."""
    if not cfg.checkpoint:
        raise ValueError("checkpoint: the `ddpg` scheme needs checkpoint=<training run dir or .pt file>")
    from .agents.policy import evaluate_policy

    t0 = time.perf_counter()
    rate, _, _ = evaluate_policy(cfg.checkpoint, channels, refine_steps=None, device=channels.device)
    ms = 1e3 * (time.perf_counter() - t0) / channels.batch_size
    return scheme_rows("ddpg_heldout", rate, bandwidth_hz=scenario.bandwidth_hz, solve_time_ms=ms,
                       distance_m=distance_m)


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="evaluate")
@clean_errors
def main(cfg: DictConfig) -> None:
    evaluate(cfg, cfg.out_dir or hydra_run_dir("runs/evaluate/latest"))


if __name__ == "__main__":
    main()
