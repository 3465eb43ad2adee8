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

``--speed``: ``ao`` and ``rcg`` before / after on the same seeded channels in the same run, one
torch thread, B = 64: iid, ``scenario=paper_aperture`` I = 1 and I = 2 (and ``--k32``: K = 32, I = 2, what
``python -m ris_thz.train hop=2 users=32`` evaluates; the reference AO there runs on ``--k32-reference``
channels only, it takes minutes). "before" is the solver of commit ``REFERENCE_COMMIT`` loaded from git
(ao.py, rcg.py, phases.py, base.py of that commit; the other modules are today's), so the ratio stays
reproducible after later commits. ms per channel: median of ``--repeats`` runs (the reference: one run).

Convergence table (``--convergence`` alone, ``--no-convergence`` to leave it out): ao divided by a manifold
reference channel by channel (min, mean, channels below 0.995) on small Rayleigh channels with a strong direct
link (I = 2, M = 4, K = 1 and 2, :func:`strong_direct_link_sets`), where AO's element steps crawl across plateaus;
"before" is the ao of ``PLATEAU_COMMIT`` (stopped on a per-iteration gain), the reference rcg with
``--reference-restarts`` restarts and ``--reference-iters`` iterations without early stop.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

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


REFERENCE_COMMIT = "0e3eb6d"  # the last commit before the fast AO
_REPO = Path(__file__).resolve().parent.parent


def reference_solvers(commit: str = REFERENCE_COMMIT) -> dict:
    """{"ao", "rcg"} -> solver function of ``commit`` (its phases / base / ao / rcg modules loaded from git,
    relative imports of those four rewired to each other), or {} when git or the commit is not available."""
    mods: dict = {}
    for name in ("phases", "base", "ao", "rcg"):
        try:
            src = subprocess.run(["git", "-C", str(_REPO), "show", f"{commit}:ris_thz/beamforming/{name}.py"],
                                 capture_output=True, text=True, check=True).stdout
        except (OSError, subprocess.CalledProcessError):
            return {}
        for dep in mods:
            src = src.replace(f"from .{dep} import", f"from ris_thz.beamforming._ref_{dep} import")
        modname = f"ris_thz.beamforming._ref_{name}"
        mod = importlib.util.module_from_spec(importlib.util.spec_from_loader(modname, loader=None))
        mod.__package__ = "ris_thz.beamforming"
        sys.modules[modname] = mod
        exec(compile(src, f"{commit}:ris_thz/beamforming/{name}.py", "exec"), mod.__dict__)
        mods[name] = mod
    return {"ao": mods["ao"].alternating_optimisation, "rcg": mods["rcg"].riemannian_ascent}


def _run_solver(fn, channels, power: float, seed: int = 0) -> tuple:
    """(sum rate [B] on the original channels, wall s, CPU s) of a registry-style solver fn(problem), timed like
    solve()."""
    from ris_thz.beamforming.base import normalise
    from ris_thz.system import cascaded_channel, normalize_power, project_unit_modulus, sum_rate

    start, cpu = time.perf_counter(), time.process_time()
    problem, sqrt_p = normalise(channels, power, None, make_generator(seed, channels.device))
    out = fn(problem)
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    F = normalize_power(out["F"], sqrt_p.square())
    h = cascaded_channel(channels.H, channels.g, channels.w, [project_unit_modulus(t) for t in out["phases"]])
    return sum_rate(h, F, channels.noise_tensor()), elapsed, cpu


def speed_settings(channels: int = 64, k32: bool = False) -> list[tuple]:
    """(label, Channels, P_t) of the --speed table: iid, paper_aperture I = 1, I = 2 (+ K = 32, I = 2)."""
    from hydra import compose, initialize_config_dir

    from ris_thz.channel import as_scenario_config, sample_channels, tx_power_w
    from ris_thz.config import CONF_DIR

    out = [("iid M=N=K=4", sample_iid_channels(channels, antennas=4, users=4, ris_elements=[4],
                                                generator=make_generator(2024)), 1000.0)]
    sizes = [(1, 4), (2, 4)] + ([(2, 32)] if k32 else [])
    for hops, users in sizes:
        with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
            cfg = compose("train", overrides=["scenario=paper_aperture", f"hop={hops}", f"users={users}",
                                              "antennas=8", "ris_elements=64", "distance=10"])
        sc = as_scenario_config(cfg.scenario)
        ch = sample_channels(sc, channels, generator=make_generator(7 + hops))
        out.append((f"paper_aperture I={hops} K={users}", ch, tx_power_w(sc)))
    return out


def speed_rows(channels: int = 64, repeats: int = 3, k32: bool = False, k32_reference: int = 4,
               commit: str = REFERENCE_COMMIT) -> list[dict]:
    """ao / rcg today vs ``commit`` (default ``REFERENCE_COMMIT``, module doc), one torch thread."""
    from ris_thz.beamforming.ao import alternating_optimisation
    from ris_thz.beamforming.rcg import riemannian_ascent
    from ris_thz.channel import Channels

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    ref = reference_solvers(commit)
    if not ref:
        print(f"--speed: git or commit {commit} not available, no reference columns")
    rows = []
    try:
        for label, ch, power in speed_settings(channels, k32):
            ref_ch = ch
            if ch.num_users > 8:  # the reference AO at K = 32 takes minutes: a few channels only
                ref_ch = Channels(H=[h[:k32_reference] for h in ch.H], g=ch.g[:k32_reference],
                                  w=ch.w[:k32_reference], noise_power=ch.noise_power)
            floor = solve("zf_wf" if ch.num_users <= ch.num_antennas else "rzf", ch, power=power, phase_init="ones")
            for name, new in (("ao", alternating_optimisation), ("rcg", riemannian_ascent)):
                times, cpus, rate = [], [], None
                for _ in range(repeats):
                    rate, t, c = _run_solver(new, ch, power)
                    times.append(t)
                    cpus.append(c)
                row = {"setting": label, "solver": name, "B": ch.batch_size, "mean": rate.double().mean().item(),
                       "ms": 1e3 * statistics.median(times) / ch.batch_size,
                       "cpu_ms": 1e3 * statistics.median(cpus) / ch.batch_size,
                       "theta1": floor.sum_rate.double().mean().item(),
                       "below_theta1": int((rate < floor.sum_rate * (1 - 1e-6)).sum())}
                if name in ref:
                    old, t, c = _run_solver(ref[name], ref_ch, power)
                    same = rate[: ref_ch.batch_size].double().mean().item()
                    row.update(ref_B=ref_ch.batch_size, ref_mean=old.double().mean().item(),
                               ref_ms=1e3 * t / ref_ch.batch_size, ref_cpu_ms=1e3 * c / ref_ch.batch_size,
                               quality=same / old.double().mean().item())
                    row["speedup"] = row["ref_ms"] / row["ms"]
                rows.append(row)
                _print_speed([row], header=len(rows) == 1)
    finally:
        torch.set_num_threads(threads)
    return rows


def _print_speed(rows: list[dict], header: bool = True) -> None:
    if header:
        print("ms/ch: wall (CPU) ms per channel; after/before: mean sum rate ratio on the same channels; "
              "<theta=1: channels below the closed form at theta = 1")
        print(f"{'setting':<26} {'solver':<5} {'B':>3} {'before':>9} {'ms/ch':>15} {'after':>9} {'ms/ch':>15} "
              f"{'speed-up':>8} {'after/before':>12} {'theta=1':>8} {'<theta=1':>8}")
    for r in rows:
        ms = f"{r['ms']:.1f} ({r['cpu_ms']:.1f})"
        before = f"{'-':>9} {'-':>15}"
        if "ref_mean" in r:
            ref_ms = f"{r['ref_ms']:.1f} ({r['ref_cpu_ms']:.1f})"
            before = f"{r['ref_mean']:>9.4f} {ref_ms:>15}"
        ratio = (f"{r['speedup']:>7.1f}x {r['quality']:>12.4f}" if "ref_mean" in r else f"{'-':>8} {'-':>12}")
        note = f" (before on {r['ref_B']} ch)" if "ref_B" in r and r["ref_B"] != r["B"] else ""
        print(f"{r['setting']:<26} {r['solver']:<5} {r['B']:>3} {before} {r['mean']:>9.4f} {ms:>15} {ratio} "
              f"{r['theta1']:>8.4f} {r['below_theta1']:>8d}{note}", flush=True)


PLATEAU_COMMIT = "5c606fd"  # the last commit whose AO stopped on a per-iteration gain (the "before" of the rows below)


def strong_direct_link_sets(channels: int = 64) -> list[tuple]:
    """(label, Channels, P_t) of the convergence table: Rayleigh I = 2, M = 4, direct link 10x (variance 100
    against ~N_1 N_2 = 48 for the cascade), P / sigma^2 = 10, seed 11: K = 1 with N = (8, 6) and (6, 8), K = 2
    with N = (8, 6). Small channels where AO's element steps crawl (module doc of ris_thz.beamforming.ao)."""
    from ris_thz.channel import Channels

    out = []
    for users, elements in ((1, (8, 6)), (1, (6, 8)), (2, (8, 6))):
        ch = sample_iid_channels(channels, antennas=4, users=users, ris_elements=list(elements),
                                 generator=make_generator(11), dtype=torch.complex128)
        out.append((f"K={users} N={elements[0]},{elements[1]}", Channels(H=ch.H, g=ch.g, w=10.0 * ch.w,
                                                                         noise_power=1.0), 10.0))
    return out


def convergence_rows(channels: int = 64, reference_restarts: int = 16, reference_iters: int = 800) -> list[dict]:
    """ao / manifold reference per channel (min, mean, channels below 0.995) on :func:`strong_direct_link_sets`,
    for today's ao and that of ``PLATEAU_COMMIT``; the reference is rcg with ``reference_restarts`` restarts run
    ``reference_iters`` iterations (tol = 0, no early stop). One torch thread."""
    from ris_thz.beamforming.ao import alternating_optimisation

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    before = reference_solvers(PLATEAU_COMMIT).get("ao")
    rows = []
    try:
        for label, ch, power in strong_direct_link_sets(channels):
            ref = solve("rcg", ch, power=power, seed=0, restarts=reference_restarts, max_iters=reference_iters,
                        tol=0.0).sum_rate.double()
            row = {"setting": label, "B": ch.batch_size, "reference": ref.mean().item()}
            for key, fn in (("before", before), ("after", alternating_optimisation)):
                if fn is None:
                    continue
                rate, t, _ = _run_solver(fn, ch, power)
                q = rate.double() / ref
                row[key] = {"min": q.min().item(), "mean": q.mean().item(), "below": int((q < 0.995).sum()),
                            "ms": 1e3 * t / ch.batch_size}
            rows.append(row)
            _print_convergence([row], header=len(rows) == 1, reference=(reference_restarts, reference_iters))
    finally:
        torch.set_num_threads(threads)
    return rows


def _print_convergence(rows: list[dict], header: bool = True, reference: tuple = (16, 800)) -> None:
    if header:
        print(f"ao / manifold reference (rcg, {reference[0]} restarts x {reference[1]} iterations, tol 0) per "
              f"channel, strong direct link, I = 2, M = 4; before = ao of {PLATEAU_COMMIT}; ms/ch: wall, 1 thread")
        print(f"{'setting':<14} {'B':>3} {'reference':>9}   {'before min / mean  <0.995  ms/ch':>33}   "
              f"{'after min / mean  <0.995  ms/ch':>32}")
    for r in rows:
        cols = []
        for key in ("before", "after"):
            v = r.get(key)
            cols.append(f"{v['min']:.4f} / {v['mean']:.4f} {v['below']:>6d} {v['ms']:>6.1f}" if v else f"{'-':>31}")
        print(f"{r['setting']:<14} {r['B']:>3} {r['reference']:>9.4f}   {cols[0]:>33}   {cols[1]:>32}", flush=True)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--channels", type=int, default=256)
    parser.add_argument("--paper-channels", type=int, default=16)
    parser.add_argument("--no-paper", action="store_true")
    parser.add_argument("--speed", action="store_true", help="only the ao / rcg before-after table")
    parser.add_argument("--no-speed", action="store_true", help="leave the before-after table out (~3 min)")
    parser.add_argument("--speed-channels", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--k32", action="store_true", help="--speed: also K = 32, I = 2")
    parser.add_argument("--k32-reference", type=int, default=4, help="channels for the reference AO at K = 32")
    parser.add_argument("--reference-commit", default=REFERENCE_COMMIT,
                        help=f"--speed: the 'before' solvers (default {REFERENCE_COMMIT}; {PLATEAU_COMMIT}: the AO "
                             "with the per-iteration stopping rule)")
    parser.add_argument("--convergence", action="store_true", help="only the ao / manifold reference table")
    parser.add_argument("--no-convergence", action="store_true", help="leave the ao / reference table out (~2 min)")
    parser.add_argument("--convergence-channels", type=int, default=64)
    parser.add_argument("--reference-restarts", type=int, default=16)
    parser.add_argument("--reference-iters", type=int, default=800)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    if args.convergence:
        rows = convergence_rows(args.convergence_channels, args.reference_restarts, args.reference_iters)
        print(f"total {time.perf_counter() - start:.0f} s, torch {torch.__version__}, 1 thread")
        return rows
    if args.speed:
        rows = speed_rows(args.speed_channels, args.repeats, args.k32, args.k32_reference, args.reference_commit)
        print(f"total {time.perf_counter() - start:.0f} s, torch {torch.__version__}, 1 thread")
        return rows
    rows = iid_rows(args.channels)
    if not args.no_paper:
        rows += paper_rows(args.paper_channels)
    _print(rows)
    if not args.no_speed:
        print()
        speed_rows(args.speed_channels, args.repeats, args.k32, args.k32_reference, args.reference_commit)
    if not args.no_convergence:
        print()
        convergence_rows(args.convergence_channels, args.reference_restarts, args.reference_iters)
    print(f"total {time.perf_counter() - start:.0f} s, torch {torch.__version__}, threads {torch.get_num_threads()}")
    return rows


if __name__ == "__main__":
    main()
