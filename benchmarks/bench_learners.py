"""Learned beamformers against AO where the RIS matters (issue 10): the held-out S1-S4 table and the online
"evaluations to 95 % of AO" table.

    python -m benchmarks.bench_learners [--settings S1 S2 S3 S4] [--no-online] [--from-runs S2=DIR ...] [--out DIR]

Held-out (default): one training run per setting through the app (``ris_thz.training.run.run``, the learner's
overrides below), then its ``summary.json`` as one row: the policy's single action (one forward pass on unseen
seeded channels) as a ratio to full AO, beside ZF-WF / RZF with theta = 1 (what the RIS adds), random search
with as many evaluations (one), AO from one random start with 10 iterations (the equal-time classical
yardstick) and the policy's action followed by the same 10 AO iterations. ``--from-runs`` tabulates existing
run dirs instead of training.

Online (unless ``--no-online``): on the S2 pool, per channel, the number of sum-rate evaluations until the best action
reaches 95 % of that channel's full-AO rate, for random search, rcg (one start, one evaluation + gradient per
iteration), AO iterations (one start), the sumrate learner trained online from scratch, and the held-out
policy of the S2 run (its single action, then online fine-tuning on the pool).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from ris_thz.config import CONF_DIR

SETTINGS = {
    "S1": ("iid M=N=K=4, I=1, 30 dB", ["+experiment=iid_literature", "env.phases_precoder=zf_wf"]),
    "S2": ("paper_aperture, I=1, d=10 m", ["scenario=paper_aperture", "hop=1", "distance=10"]),
    "S3": ("paper_aperture, I=2, d=5 m", ["scenario=paper_aperture", "hop=2", "distance=5"]),
    "S4": ("paper_aperture, I=2, K=32 > M (design card)", ["scenario=paper_aperture", "hop=2", "users=32"]),
}
# The learner of the docs/results.md table (agent=sumrate network=gnn) at the budget that gives its numbers.
LEARNER = ["agent=sumrate", "network=gnn", "num_envs=128", "budget.episodes=3", "budget.episode_steps=100",
           "budget.eval_refine_steps=1", "budget.num_threads=1"]
ONLINE_TARGET = 0.95


def compose_train(overrides: list[str]):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("train", overrides=overrides)


def train_setting(name: str, out_root: Path, extra: list[str]) -> Path:
    """One app run of the learner on setting ``name``; returns its run dir."""
    from ris_thz.training.run import run

    run_dir = out_root / name
    run(compose_train(SETTINGS[name][1] + LEARNER + list(extra)), run_dir, progress=False)
    return run_dir


def policy_checks(run_dir: Path, repeats: int = 3) -> tuple[float, float]:
    """(ms per channel of the trained policy's single action, mean sum rate of the same network untrained) on
    the run's held-out channels. The time is the best of ``repeats`` (env reset + one forward pass + the env's
    projection and rate; loading the checkpoint not counted). The untrained network (same seed, same
    architecture, no update) says how much of the single action is learned and how much is the architecture
    (the GNN's unrolled alignment steps are a classical heuristic by themselves)."""
    from ris_thz.checkpoint import load_checkpoint
    from ris_thz.config import structured_config
    from ris_thz.evaluation import heldout_set
    from ris_thz.evaluation.policy import run_policy
    from ris_thz.training.policy import load_policy, policy_env
    from ris_thz.training.registry import get_agent

    state = load_checkpoint(run_dir)
    cfg = structured_config(state["config"])
    channels, _ = heldout_set(cfg, torch.device("cpu"))
    actor, _, env, _ = load_policy(run_dir, channels, steps=1, device="cpu")
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_policy(env, actor, 1)
        times.append(time.perf_counter() - t0)
    torch.manual_seed(int(cfg.seed))
    env0 = policy_env(cfg, channels, steps=1, device="cpu", stats=state.get("norm_stats"))
    untrained = get_agent(cfg.agent.algorithm).build(env0, cfg, torch.device("cpu")).actor
    rate0 = float(run_policy(env0, untrained, 1).sum_rate.mean())
    return 1e3 * min(times) / channels.batch_size, rate0


def heldout_row(name: str, run_dir: Path) -> dict:
    """One table row from a run's ``summary.json``."""
    s = json.loads((Path(run_dir) / "summary.json").read_text())
    table, label = s["schemes"], s["label"]
    ao = table.get("ao", {}).get("mean_sum_rate", float("nan"))
    theta_one = s.get("theta_one", {})
    search = next((v for k, v in table.items() if k.startswith("random_search")), {})
    refined = s.get("policy_refined", {})
    single = s["policy_single_action"]["mean_sum_rate"]
    ms, untrained = policy_checks(Path(run_dir))
    return {
        "setting": name, "description": SETTINGS.get(name, ("", []))[0], "run_dir": str(run_dir),
        "theta_one_reference": theta_one.get("reference"), "theta_one": theta_one.get("mean_sum_rate"),
        "random_search": search.get("mean_sum_rate"), "ao": ao,
        "ao_ms": table.get("ao", {}).get("mean_solve_time_ms"), "best_classical": s.get("best_classical"),
        "best_classical_rate": table.get(s.get("best_classical"), {}).get("mean_sum_rate"),
        "single_action": single, "single_action_ms": ms, "untrained_to_ao": untrained / ao if ao > 0 else float("nan"),
        "single_to_ao": single / ao if ao > 0 else float("nan"),
        "single_to_theta_one": single / theta_one["mean_sum_rate"] if theta_one.get("mean_sum_rate") else float("nan"),
        "polish_iterations": refined.get("iterations"),
        "policy_polished_to_ao": refined.get("policy_start", {}).get("ratio_to_ao"),
        "policy_polished_ms": refined.get("policy_start", {}).get("ms_per_channel"),
        "random_polished_to_ao": refined.get("random_start", {}).get("ratio_to_ao"),
        "train_s": s.get("train", {}).get("seconds_this_session"),
        # training channels (env frames) per second: each update of the sumrate learner sees num_envs fresh ones
        "train_samples_per_s": s.get("train", {}).get("frames_per_s"),
    }


def format_heldout(rows: list[dict]) -> str:
    head = (f"{'set':<4} {'theta=1 ref':>12} {'rand 1 ev':>9} {'AO':>7} {'AO ms':>7} {'policy 1 act':>12} "
            f"{'/AO':>6} {'/theta1':>8} {'ms':>6} {'untrained':>9} {'pol+10AO':>9} {'rnd+10AO':>9} {'train s':>8} "
            f"{'samples/s':>9}")
    lines = [head, "-" * len(head)]
    f = (lambda v, spec: format(v, spec) if isinstance(v, (int, float)) and v == v else "-")
    for r in rows:
        lines.append(f"{r['setting']:<4} {f(r['theta_one'], '12.3f')} {f(r['random_search'], '9.3f')} "
                     f"{f(r['ao'], '7.3f')} {f(r['ao_ms'], '7.0f')} {f(r['single_action'], '12.3f')} "
                     f"{f(r['single_to_ao'], '6.3f')} {f(r['single_to_theta_one'], '7.2f')}x "
                     f"{f(r['single_action_ms'], '6.2f')} {f(r['untrained_to_ao'], '9.3f')} "
                     f"{f(r['policy_polished_to_ao'], '9.3f')} "
                     f"{f(r['random_polished_to_ao'], '9.3f')} {f(r['train_s'], '8.0f')} "
                     f"{f(r.get('train_samples_per_s'), '9.0f')}")
    lines.append("ratios (/AO, untrained, pol+10AO = policy + 10 AO iterations, rnd+10AO = one random start + 10) "
                 "to full AO (4 screened restarts) on the same held-out channels; ms: the single action per channel; "
                 "samples/s: training channels per second; theta=1 ref: "
                 + ", ".join(sorted({str(r['theta_one_reference']) for r in rows})))
    return "\n".join(lines)


def evaluations_to_target(curve: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """curve [T, B] (rate of evaluation t), target [B] -> first 1-based t whose best-so-far reaches the target
    (inf where never)."""
    best = torch.cummax(curve.double(), dim=0).values
    hit = best >= target.double().unsqueeze(0)
    first = torch.argmax(hit.to(torch.int8), dim=0).double() + 1.0
    return torch.where(hit.any(0), first, torch.full_like(first, math.inf))


def online_stats(name: str, evals: torch.Tensor, best: torch.Tensor, ao: torch.Tensor, budget: int) -> dict:
    reached = torch.isfinite(evals)
    return {"method": name, "budget": budget, "reached_frac": float(reached.double().mean()),
            "median_evals": float(evals.median()), "best_to_ao": float((best.double() / ao.double()).mean())}


def online_table(channels_n: int, budget: int, heldout_run: Path | None, seed: int = 0) -> list[dict]:
    """The online comparison on the S2 pool (``channels_n`` held-out channels), ``budget`` evaluations."""
    from ris_thz.beamforming import solve
    from ris_thz.channel import make_generator
    from ris_thz.config import effective_config
    from ris_thz.envs import make_env
    from ris_thz.evaluation import heldout_set
    from ris_thz.training.registry import get_agent

    learner_keys = [o for o in LEARNER if not o.startswith(("budget.episodes=", "budget.episode_steps=", "num_envs="))]
    cfg = effective_config(compose_train(SETTINGS["S2"][1] + learner_keys + [
        "mode=online", f"budget.eval_channels={channels_n}", "budget.episodes=1", f"budget.episode_steps={budget}"]))
    channels, eval_seed = heldout_set(cfg, torch.device("cpu"))
    power = float(cfg.tx_power_w)
    ao = solve("ao", channels, power=power, seed=eval_seed).sum_rate.double()
    target = ONLINE_TARGET * ao
    rows = []
    gen = make_generator(seed + 1)
    curve = torch.stack([solve("random", channels, power=power, generator=gen, tries=1,
                               precoder=str(cfg.env.phases_precoder)).sum_rate for _ in range(budget)])
    rows.append(online_stats(f"random search ({cfg.env.phases_precoder})", evaluations_to_target(curve, target),
                             curve.max(0).values, ao, budget))
    for solver, opts in (("rcg", {"polish_iters": 0, "tol": 0.0, "patience": budget + 1}),
                         ("ao", {"tol": 0.0, "patience": budget + 1})):
        res = solve(solver, channels, power=power, generator=make_generator(seed + 2), restarts=1,
                    max_iters=budget, phase_init="random", **opts)
        hist = res.history  # [T, B] per iteration (best restart = the only one)
        rows.append(online_stats(f"{solver}, 1 random start (iterations)", evaluations_to_target(hist, target),
                                 res.sum_rate, ao, budget))

    K = channels.num_users
    aligned = solve("align", channels, power=power).sum_rate.double()
    evals = torch.where(aligned >= target, torch.full_like(aligned, float(K)), torch.full_like(aligned, math.inf))
    rows.append(online_stats(f"align (classical, K = {K} evaluations)", evals, aligned, ao, K))

    def learner_curve(checkpoint: Path | None) -> torch.Tensor:
        env = make_env(cfg, batch_size=channels.batch_size, device=torch.device("cpu"), channels=channels)
        env.set_seed(int(cfg.seed))
        torch.manual_seed(int(cfg.seed))
        learner = get_agent("sumrate").build(env, cfg, torch.device("cpu"))
        if checkpoint is not None:
            state = torch.load(Path(checkpoint) / "checkpoint.pt", weights_only=False)
            learner.actor.load_state_dict(state["agent"]["actor"])
        learner.train(True)
        return torch.stack([learner.update(env)[1].detach().double() for _ in range(budget)])

    curve = learner_curve(None)
    rows.append(online_stats("sumrate+gnn online, from scratch", evaluations_to_target(curve, target),
                             curve.max(0).values, ao, budget))
    if heldout_run is not None and (Path(heldout_run) / "checkpoint.pt").exists():
        curve = learner_curve(Path(heldout_run))
        rows.append(online_stats("sumrate+gnn: held-out policy, then online", evaluations_to_target(curve, target),
                                 curve.max(0).values, ao, budget))
    return rows


def format_online(rows: list[dict], n: int) -> str:
    lines = [f"S2 pool of {n} channels: sum-rate evaluations (iterations for rcg / ao) until the best action of a "
             f"channel reaches {ONLINE_TARGET:.0%} of its full-AO rate",
             f"{'method':<44} {'reached':>8} {'median':>8} {'best/AO':>8}"]
    for r in rows:
        lines.append(f"{r['method']:<44} {r['reached_frac']:>7.0%} {r['median_evals']:>8.0f} {r['best_to_ao']:>8.3f}")
    lines.append(f"(budget {rows[0]['budget']} evaluations per channel unless stated; median over channels, inf = not "
                 "reached; best/AO = mean over channels of the best rate within the budget / full AO)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", nargs="+", default=["S2", "S3"], choices=sorted(SETTINGS))
    parser.add_argument("--from-runs", nargs="+", default=None, metavar="SETTING=DIR",
                        help="tabulate existing run dirs (e.g. S2=runs/s2) instead of training")
    parser.add_argument("--no-online", dest="online", action="store_false", help="skip the online table (S2 pool)")
    parser.add_argument("--online-channels", type=int, default=32)
    parser.add_argument("--online-budget", type=int, default=300)
    parser.add_argument("--out", default=None, help="keep the run dirs here (default: a temporary dir)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("overrides", nargs="*", help="extra training overrides for every setting")
    args = parser.parse_args(argv)
    tmp = None if args.out else tempfile.TemporaryDirectory()
    root = Path(args.out or tmp.name)
    try:
        if args.from_runs:
            runs = dict(item.split("=", 1) for item in args.from_runs)
        else:
            runs = {}
            for name in args.settings:
                t0 = time.perf_counter()
                runs[name] = train_setting(name, root, args.overrides)
                print(f"  {name}: trained and evaluated in {time.perf_counter() - t0:.0f} s", flush=True)
        rows = [heldout_row(name, Path(d)) for name, d in runs.items()]
        print(format_heldout(rows))
        result = {"heldout": rows}
        if args.online:
            online = online_table(args.online_channels, args.online_budget, runs.get("S2"))
            print("\n" + format_online(online, args.online_channels))
            result["online"] = online
        if args.json:
            print(json.dumps(result, indent=2))
        return result
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
