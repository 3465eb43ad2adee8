"""Training throughput of the DDPG app: env steps/s, frames/s, gradient updates/s, update-to-data ratio.

    python -m benchmarks.bench_train [--steps 600] [--repeats 3] [--num-envs 64] [--device cpu] [--extra k=v ...]

Two tables, one torch thread, the iid scenario with M = N = K = 4, I = 1, SNR 30 dB:

1. The hand-written peer's regime (1 env, minibatch W = 16, one update per env step, the paper's widths):
   :mod:`benchmarks.handwritten_ddpg` (plain torch, no TorchRL; the yardstick) against
   ``ris_thz.train agent=ddpg_paper num_envs=1 network=paper``, alternating in this process, median of
   ``--repeats``; the ratio ours / yardstick (target >= 2).
2. The batched mode with the default agent (``agent=ddpg``, its default network, minibatch 256) at
   ``--num-envs`` envs: env steps/s, frames/s, gradient updates/s and the update-to-data ratio
   (updates_per_batch / num_envs), at ``--updates-per-batch`` (default 1 and 8).

Under each table, the *floor*: the same networks' bare update maths in plain torch on random data (no env, no
replay, no logging; :func:`benchmarks.handwritten_ddpg.update_floor`) with torch's default, the foreach and the
fused Adam -- the most updates/s any loop with these networks reaches on this machine, and (1 env) the largest
ratio to the yardstick a loop doing the same updates could reach if nothing but the maths cost time.

``--extra`` adds overrides to our runs (e.g. ``agent.adam=fused``). Timings are training only (no setup,
no evaluation), as the run's summary reports them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import torch
from hydra import compose, initialize_config_dir

from ris_thz.checkpoint import load_checkpoint
from ris_thz.config import CONF_DIR

REFERENCE_STEPS_PER_S = 180.0  # the public reproduction as measured in issue 15 (idle machine)
BASE = ["scenario=iid", "hop=1", "users=4", "antennas=4", "ris_elements=4", "budget=smoke", "budget.num_threads=1",
        "budget.eval_refine_steps=1", "budget.eval_channels=4", "budget.eval_polish_iters=0",
        "budget.checkpoint_interval=1000000", "eval_schemes=[]"]


def measure(num_envs: int, steps: int, *, agent: str = "ddpg", device: str = "cpu", updates_per_batch: int | None = None,
            network: str | None = "paper", batch_size: int | None = None, episode_steps: int = 20,
            random_steps: int = 5, extra: list[str] | None = None) -> dict:
    """One ``ris_thz.train`` run of ``steps`` env steps (episodes of ``episode_steps``) and its training rates
    (``network=None``: the app's default network; ``benchmarks/gpu.py`` times the paper's widths)."""
    from ris_thz.train import run

    overrides = [*BASE, f"agent={agent}", f"num_envs={num_envs}", f"device={device}",
                 f"budget.episodes={max(1, steps // episode_steps)}", f"budget.episode_steps={episode_steps}",
                 f"budget.init_random_frames={num_envs * random_steps}", f"logger.log_interval={episode_steps}"]
    overrides += [f"network={network}"] * (network is not None)
    overrides += [f"agent.batch_size={batch_size}"] * (batch_size is not None)
    overrides += [f"agent.updates_per_batch={updates_per_batch}"] * (updates_per_batch is not None)
    overrides += list(extra or [])
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("train", overrides=overrides)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = run(cfg, tmp, progress=False)
        wall = time.perf_counter() - t0
        sizes = load_checkpoint(tmp)  # the networks' input / output widths, for the maths floor
    t = summary["train"]
    upb = int(cfg.agent.updates_per_batch)
    return {
        "agent": agent, "num_envs": num_envs, "device": device, "network": str(cfg.network.name),
        "batch_size": int(cfg.agent.batch_size), "updates_per_batch": upb, "env_steps": t["env_steps"],
        "frames_per_s": t["frames_per_s"], "env_steps_per_s": t["env_steps_per_s"],
        "updates_per_s": t["updates_per_s"], "update_to_data": upb / num_envs, "wall_s_incl_setup": wall,
        "obs_dim": int(sizes["obs_dim"]), "action_dim": int(sizes["action_dim"]),
        "hidden": int(cfg.network.actor_hidden[0]), "gamma": float(cfg.agent.gamma), "adam": str(cfg.agent.adam),
    }


def yardstick_table(steps: int, repeats: int, extra: list[str] | None = None) -> dict:
    """The hand-written loop and ours in its regime, alternating; medians and the ratio."""
    from . import handwritten_ddpg

    ours, hand, floors, row, hand_run = [], [], [], {}, {}
    for _ in range(repeats):  # alternating, the floor right after: a changing machine load hits all three alike
        hand_run = handwritten_ddpg.run(steps, batch=16, warmup=64, T=20)
        hand.append(hand_run["env_steps_per_s"])
        row = measure(1, steps, agent="ddpg_paper", network="paper", random_steps=64, extra=extra)
        ours.append(row["env_steps_per_s"])
        floors.append(floor_ms(row, batch=16))
    return {"steps": steps, "repeats": repeats, "handwritten_steps_per_s": statistics.median(hand),
            "ours_steps_per_s": statistics.median(ours), "ratio": statistics.median(ours) / statistics.median(hand),
            "handwritten_all": hand, "ours_all": ours, "extra": list(extra or []),
            "floor": floor_row(row, floors, batch=16, yardstick={"seconds": steps / statistics.median(hand),
                                                                 "updates": hand_run["updates"]})}


ADAMS = ("default", "foreach", "fused")


def floor_ms(run: dict, *, batch: int) -> dict[str, float]:
    """ms per update of the bare update maths of ``run``'s networks
    (:func:`benchmarks.handwritten_ddpg.update_floor`), with torch's default, the foreach and the fused Adam."""
    from . import handwritten_ddpg

    return {adam: handwritten_ddpg.update_floor(run["obs_dim"], run["action_dim"], batch=batch, hidden=run["hidden"],
                                                gamma=run["gamma"], adam=adam) for adam in ADAMS}


def floor_row(run: dict, floors: list[dict[str, float]], *, batch: int, yardstick: dict | None = None) -> dict:
    """The floor's medians over repeats: ms per update and the most updates/s any loop with these networks could
    reach. With the yardstick's run (seconds, updates): the largest ratio to it that a loop doing the same updates
    could reach if everything but the update maths cost nothing, and the share of its time that is maths."""
    out = {"batch": batch, "hidden": run["hidden"], "obs_dim": run["obs_dim"], "action_dim": run["action_dim"]}
    for adam in ADAMS:
        ms = statistics.median(f[adam] for f in floors)
        out[f"ms_{adam}"] = ms
        out[f"max_updates_per_s_{adam}"] = 1e3 / ms
        if yardstick:
            out[f"max_ratio_{adam}"] = yardstick["seconds"] / (yardstick["updates"] * ms / 1e3)
    if yardstick:
        out["yardstick_maths_share"] = 1 / out["max_ratio_default"]
    return out


def batched_table(num_envs: int, steps: int, repeats: int, updates: list[int], device: str = "cpu",
                  extra: list[str] | None = None) -> list[dict]:
    rows, floors = [], []
    for upb in updates:
        runs = []
        for _ in range(repeats):
            runs.append(measure(num_envs, steps, device=device, updates_per_batch=upb, network=None, extra=extra))
            floors.append(floor_ms(runs[-1], batch=runs[-1]["batch_size"]))  # the same networks at every UTD
        row = dict(runs[0])
        for key in ("frames_per_s", "env_steps_per_s", "updates_per_s"):
            row[key] = statistics.median(r[key] for r in runs)
        row["extra"] = list(extra or [])
        rows.append(row)
    rows[0]["floor"] = floor_row(rows[0], floors, batch=rows[0]["batch_size"])
    return rows


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="env steps of the 1-env runs")
    parser.add_argument("--batched-steps", type=int, default=200, help="env steps of the batched runs")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--updates-per-batch", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--extra", nargs="*", default=[], help="overrides for our runs, e.g. agent.adam=fused")
    parser.add_argument("--skip-yardstick", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    out = {}
    if not args.skip_yardstick:
        y = out["yardstick"] = yardstick_table(args.steps, args.repeats, args.extra)
        if not args.json:
            print(f"1 env, W = 16, UTD 1, widths 512 ({args.steps} steps, median of {args.repeats}, 1 thread)"
                  + (f", ours with {' '.join(args.extra)}" if args.extra else ""))
            print(f"  hand-written PyTorch DDPG {y['handwritten_steps_per_s']:8.1f} env+update steps/s")
            print(f"  ris_thz agent=ddpg_paper  {y['ours_steps_per_s']:8.1f} env+update steps/s   "
                  f"ratio {y['ratio']:.2f}x (target >= 2)")
            print_floor(y["floor"], "the yardstick")
    rows = out["batched"] = batched_table(args.num_envs, args.batched_steps, args.repeats, args.updates_per_batch,
                                          args.device, args.extra)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"batched, agent=ddpg (network {rows[0]['network']}, minibatch {rows[0]['batch_size']}), "
              f"median of {args.repeats}")
        print(f"{'B':>6} {'frames/s':>10} {'env steps/s':>12} {'updates/s':>10} {'UTD':>8}")
        for r in rows:
            print(f"{r['num_envs']:>6} {r['frames_per_s']:>10.0f} {r['env_steps_per_s']:>12.1f} "
                  f"{r['updates_per_s']:>10.1f} {r['update_to_data']:>8.4f}")
        print_floor(rows[0]["floor"], None)
    return out


def print_floor(f: dict, against: str | None) -> None:
    """The maths floor lines under a table (see :func:`floor_row`)."""
    print(f"  floor: the bare update maths (W = {f['batch']}, widths {f['hidden']}, D_s = {f['obs_dim']}, "
          f"D_a = {f['action_dim']}), plain torch, no env / replay / logging:")
    for adam in ADAMS:
        line = (f"    Adam {adam:<8} {f[f'ms_{adam}']:7.2f} ms/update = at most "
                f"{f[f'max_updates_per_s_{adam}']:7.1f} updates/s")
        if against and f"max_ratio_{adam}" in f:
            line += f", at most {f[f'max_ratio_{adam}']:.2f}x {against}"
        print(line)
    if against and "yardstick_maths_share" in f:
        print(f"    the update maths (default Adam) is {100 * f['yardstick_maths_share']:.0f} % of {against}'s time")


if __name__ == "__main__":
    main()
