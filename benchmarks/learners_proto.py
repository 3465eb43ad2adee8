"""Learned beamformers trained on the exact sum rate vs AO (``python -m benchmarks.learners_proto --setting S2``).

Settings (scenario=paper_aperture, M = 8, K = 4, N = 64, rician_k = 1, train.yaml defaults otherwise):
  S2: I = 1, d = 10 m;   S3: I = 2, d = 5 m.
Held-out: 64 channels of ``sample_channels(scenario, 64, generator=make_generator(1234))``, never trained on
(training channels come from the env's own generator, seeded with --seed).

Rows: ZF-WF / RZF / WMMSE at theta = 1; AO defaults; AO from 1 random start, 10 iterations; for each learned
policy: the single action (one forward pass incl. its differentiable precoder), ms per channel (batched 64,
median of 20), ratio to full AO, its phases + WMMSE, its phases as AO's start + 10 iterations; training time.
Every run uses ``torch.set_num_threads(1)`` (the 2-core machine is shared).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

SETTINGS = {
    "S2": ["hop=1", "distance=10"],
    "S3": ["hop=2", "distance=5"],
}
COMMON = ["scenario=paper_aperture", "antennas=8", "users=4", "ris_elements=64", "rician_k=1",
          "env.action_mode=phases", "env.phases_precoder=rzf", "env.keep_state=true", "env.normalization=none"]


def compose_cfg(setting: str, extra: list[str] = ()):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import ris_thz.config

    with initialize_config_dir(config_dir=ris_thz.config.CONF_DIR, version_base=None):
        cfg = compose("train", overrides=COMMON + SETTINGS[setting] + list(extra))
    OmegaConf.resolve(cfg)
    return cfg


def heldout_channels(cfg, n: int = 64, seed: int = 1234):
    from ris_thz.channel import make_generator, sample_channels
    from ris_thz.channel.config import as_scenario_config

    sc = as_scenario_config(cfg.scenario)
    return sc, sample_channels(sc, n, generator=make_generator(seed))


def train_policy(cfg, net_cfg: dict, *, steps: int, batch: int, lr: float, precoder: str, seed: int,
                 grad_clip: float = 1.0, log_every: int = 250, lr_final: float = 0.1, time_limit_s: float = 1e9):
    """(actor, wall seconds, log) after ``steps`` sumrate_update steps on fresh channels (cosine lr decay)."""
    from ris_thz.agents.exact import sumrate_update
    from ris_thz.agents.gnn import make_gnn_actor
    from ris_thz.envs import make_env

    torch.manual_seed(seed)
    cfg = cfg.copy()
    cfg.seed = seed
    env = make_env(cfg, batch_size=batch, device="cpu")
    actor = make_gnn_actor(env, net_cfg)
    opt = torch.optim.Adam(actor.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps, eta_min=lr * lr_final)
    log, t0, run = [], time.perf_counter(), 0.0
    for step in range(1, steps + 1):
        out = sumrate_update(env, actor, opt, grad_clip=grad_clip, precoder=precoder, scheduler=sched)
        run = out["sum_rate"] if step == 1 else 0.98 * run + 0.02 * out["sum_rate"]
        if step % log_every == 0 or step == steps:
            log.append({"step": step, "train_rate_ema": run, "s": time.perf_counter() - t0})
            print(f"    step {step:5d}  train C (ema) {run:.3f}  {time.perf_counter() - t0:6.1f} s", flush=True)
        if time.perf_counter() - t0 > time_limit_s:
            break
    return actor, time.perf_counter() - t0, log


@torch.no_grad()
def evaluate_policy(cfg, actor, channels, power: float, precoder: str, *, ao_ref: torch.Tensor) -> dict:
    """Single action (+ timing), its phases + WMMSE, its phases as AO start (10 iterations)."""
    from ris_thz.agents.exact import feasible_action
    from ris_thz.beamforming import solve
    from ris_thz.envs import make_env
    from ris_thz.system import sum_rate

    env = make_env(cfg, batch_size=channels.batch_size, device="cpu", channels=channels)
    td = env.reset()
    base = env.base_env
    actor.eval()

    def once():
        a = actor(td.clone(False)).get("action")
        return feasible_action(base, a, precoder)

    once()
    times = []
    for _ in range(20):
        t = time.perf_counter()
        F, theta, h = once()
        times.append(time.perf_counter() - t)
    ms = 1e3 * sorted(times)[len(times) // 2] / channels.batch_size
    single = sum_rate(h, F, base._noise)
    theta = [t.to(channels.w.dtype) for t in theta]
    wm = solve("wmmse", channels, power=power, phases=theta).sum_rate
    ao10 = solve("ao", channels, power=power, phases=theta, restarts=1, max_iters=10)
    return {"single": single.mean().item(), "ms_per_channel": ms, "ratio_to_ao": (single.mean() / ao_ref.mean()).item(),
            "phases+wmmse": wm.mean().item(), "start+ao10": ao10.sum_rate.mean().item(),
            "start+ao10_ms": 1e3 * ao10.time_per_channel_s,
            "start+ao10_ratio": (ao10.sum_rate.mean() / ao_ref.mean()).item()}


@torch.no_grad()
def single_user_alignment(channels, power: float, iters: int = 10, precoder: str = "wmmse3") -> torch.Tensor:
    """The registered classical heuristic ``solve("align")`` (ris_thz.beamforming.alignment): sum rates [B]."""
    from ris_thz.beamforming import solve

    return solve("align", channels, power=power, rounds=iters, precoder=precoder).sum_rate


def baselines(channels, power: float, cache: str | None = None) -> dict:
    from ris_thz.beamforming import solve

    if cache and Path(cache).exists():
        return torch.load(cache)
    rows = {}
    for label, name, opts in [("zf_wf theta=1", "zf_wf", {}), ("rzf theta=1", "rzf", {}),
                              ("wmmse theta=1", "wmmse", {}), ("ao random start, 10 it", "ao",
                                                               dict(phase_init="random", restarts=1, max_iters=10)),
                              ("ao defaults", "ao", {})]:
        bf = solve(name, channels, power=power, seed=0, **opts)
        rows[label] = {"mean": bf.sum_rate.mean().item(), "ms_per_channel": 1e3 * bf.time_per_channel_s,
                       "rate": bf.sum_rate}
    t = time.perf_counter()
    r = single_user_alignment(channels, power)
    rows["single-user alignment, best of K (classical)"] = {
        "mean": r.mean().item(), "ms_per_channel": 1e3 * (time.perf_counter() - t) / channels.batch_size, "rate": r}
    if cache:
        Path(cache).parent.mkdir(parents=True, exist_ok=True)
        torch.save(rows, cache)
    return rows


VARIANTS = {
    # name: (network config, training precoder)
    "gnn_r5_wmmse3": (dict(arch="gnn", phase_head="both", refine_steps=5), "wmmse3"),  # recommended
    "gnn_r3_chains5_wmmse3": (dict(arch="gnn", phase_head="both", refine_steps=3, user_chains=5), "wmmse3"),
    "gnn_r5_rzf": (dict(arch="gnn", phase_head="both", refine_steps=5), "rzf"),
    "gnn_wmmse3": (dict(arch="gnn", phase_head="both"), "wmmse3"),  # pure one-pass network, no unrolled steps
    "gnn_rzf": (dict(arch="gnn", phase_head="both"), "rzf"),
    "gnn_linear_wmmse3": (dict(arch="gnn", phase_head="linear"), "wmmse3"),  # Jiang's head only
    "mlp_wmmse3": (dict(arch="mlp", phase_head="linear"), "wmmse3"),
    "mlp_rzf": (dict(arch="mlp", phase_head="linear"), "rzf"),
}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setting", choices=sorted(SETTINGS), default="S2")
    p.add_argument("--variants", default="gnn_r5_wmmse3", help=f"comma list of {sorted(VARIANTS)}")
    p.add_argument("--steps", type=int, default=800)
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--hidden", type=int, default=128)
    p.add_argument("--refine", type=int, default=None, help="override refine_steps of the gnn variants")
    p.add_argument("--layers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit", type=float, default=1e9, help="stop training after this many seconds")
    p.add_argument("--out", default=None, help="write the results as JSON here")
    p.add_argument("--baseline-cache", default="runs/learners_proto/baselines_{setting}.pt",
                   help="baseline rows are computed once and reused from this file ('' = always recompute)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)

    cfg = compose_cfg(args.setting)
    sc, channels = heldout_channels(cfg)
    from ris_thz.channel import tx_power_w

    power = float(tx_power_w(sc))
    print(f"== {args.setting}: {' '.join(SETTINGS[args.setting])}, 64 held-out channels (seed 1234)", flush=True)
    base = baselines(channels, power, args.baseline_cache.format(setting=args.setting) or None)
    ao_ref = base["ao defaults"]["rate"]
    for k, v in base.items():
        ratio = v["mean"] / ao_ref.mean().item()
        print(f"  {k:<46} {v['mean']:7.3f}  ({ratio:6.1%} of AO)  {v['ms_per_channel']:8.2f} ms/ch")
    results = {"setting": args.setting, "baselines": {k: {kk: vv for kk, vv in v.items() if kk != "rate"}
                                                      for k, v in base.items()}, "learned": {}}
    for name in args.variants.split(","):
        net, precoder = VARIANTS[name]
        net = dict(net, hidden=args.hidden, layers=args.layers)
        if args.refine is not None and net["arch"] == "gnn":
            net["refine_steps"] = args.refine
        print(f"-- {name}: {net}, precoder {precoder}, {args.steps} steps x {args.batch}, lr {args.lr}, "
              f"seed {args.seed}", flush=True)
        actor, wall, log = train_policy(cfg, net, steps=args.steps, batch=args.batch, lr=args.lr, precoder=precoder,
                                        seed=args.seed, time_limit_s=args.time_limit)
        ev = evaluate_policy(cfg, actor, channels, power, precoder, ao_ref=ao_ref)
        ev.update(train_s=wall, steps=log[-1]["step"], log=log)
        results["learned"][name] = ev
        print(f"  single action {ev['single']:.3f} ({ev['ratio_to_ao']:.1%} of AO) {ev['ms_per_channel']:.3f} ms/ch | "
              f"phases+WMMSE {ev['phases+wmmse']:.3f} | start+AO10 {ev['start+ao10']:.3f} "
              f"({ev['start+ao10_ratio']:.1%}) | train {wall:.0f} s", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
