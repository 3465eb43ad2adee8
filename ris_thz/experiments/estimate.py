"""Wall-time estimate of a figures run, before it starts: ``python -m ris_thz.figures scale=paper estimate=true``.

Every figure's plan is the one :func:`ris_thz.experiments.runner.run_figure` runs
(:func:`ris_thz.experiments.runner.figure_plan`: the same overrides, the same parts); every (panel, curve) part
is walked and its work counted:

* ``solve``: a classical scheme (``run_schemes``) on ``figure.num_channels`` channels at every distance
  (one batched call per distance, the figure's ``solver_options`` at that scale);
* ``policy_train`` / ``policy_eval`` / ``polish``: a ``method: policy`` curve's held-out training run
  (``episodes x episode_steps`` updates on ``num_envs`` channels), its single action on the channels of its own
  evaluation and of every distance, the run's ``eval_polish_iters`` refinement (two AO / RCG solves);
* ``online_train`` / ``random_search`` / ``polish``: an online DDPG run (``episodes x episode_steps`` env steps of
  ``num_envs`` frames, ``agent.updates_per_batch`` updates after ``budget.init_random_frames``) per seed (steps /
  cdf figures) or per distance (``figure.drl_method=drl``), its random-search reference with as many tries as it
  took env steps, and its refinement;
* ``wideband``: ``fig_wideband``'s centre AO and every design per (panel, bandwidth, distance / N_i) point;
* ``solve`` of a routing figure (``fig_routing``): every curve's scheme on ``figure.num_channels`` network channels
  at every R of ``figure.routing.num_ris`` (the learned curve only with a learner).

``estimate=true`` then *measures* the unit cost of every distinct kind of work at its real setting on this
machine (the real functions: ``run_schemes``, ``train_policy`` / ``run_drl`` with a few updates / steps,
``evaluate_policy``, ``refinement``, ``random_search``, ``solve_wideband``), growing the sample until it takes
about :data:`MEASURE_CAP_S` seconds or reaches the real batch, caches it by setting, and extrapolates linearly:
``seconds = calls x per_call + units x per_unit``. ``estimate=counts`` prints the work counts only (no
measurement). Output: a table per figure on stdout, ``estimate.csv`` (one row per work item) and
``estimate.json`` (rows, per-figure and total hours, notes) in the out dir. Nothing of a real run is changed.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from . import runner
from .config import SCALES

MEASURE_CAP_S = 4.0  # a distinct setting's sample stops growing once one sample call takes about this long
POLICY_UPDATES = 6  # updates of a measured policy run (the first is a warm-up; the median of the others counts)
ONLINE_STEPS = 8  # env steps with updates of a measured online run (after one warm-up step; their median counts)
MODES = ("measure", "counts")
NOTES = [
    "Linear extrapolation: seconds = calls x per_call + units x per_unit, both measured on samples of the real "
    "setting (sizes, scheme and solver options of this scale, network, num_envs) on this machine and thread count.",
    "AO / RCG stop early per problem (tol, patience): the sample's iteration counts, drawn at the figure's middle "
    "distance, stand for every channel and distance; near distances / high SNR may converge slower or faster, so a "
    "solve row is an estimate, not a bound. Rows whose basis is '1 size' assume no batching gain beyond the sample "
    "(an upper bound for that row).",
    "Training rows have fixed work (no early stop; budget.max_seconds caps a run and makes them an upper bound). "
    "The random-frames steps of DDPG are costed as update steps (upper bound, negligible at paper scale); a "
    "periodic checkpoint is the measured run's checkpoint.pt re-saved plus its replay.pt scaled to a full buffer. "
    "Hydra composition is counted (timed while counting); scenario plots, figure PNGs and REPORT.md are not "
    "(seconds per figure).",
]


def parse_mode(value: Any) -> Optional[str]:
    """``estimate=`` -> None (off: false / null), ``"measure"`` (true) or ``"counts"``; anything else ValueError."""
    if value is None or value is False or (isinstance(value, str) and value.lower() in ("false", "off", "")):
        return None
    if value is True or (isinstance(value, str) and value.lower() in ("true", "on", "measure")):
        return "measure"
    if isinstance(value, str) and value.lower() == "counts":
        return "counts"
    raise ValueError(f"estimate: expected true, false or counts, got {value!r}")


@dataclass
class Cost:
    """Unit cost of one kind of work: seconds = calls x per_call + units x per_unit."""

    per_call: float
    per_unit: float
    basis: str  # how it was measured, e.g. "fit 8,32 of 256 channels"
    sample_s: float = 0.0  # seconds the measurement took


@dataclass
class Work:
    """One item of a part's work."""

    kind: str  # solve | policy_train | policy_eval | polish | online_train | random_search | wideband
    what: str  # the setting in words
    key: str  # cache key of its unit cost (the setting, without distance / seed / label)
    calls: int  # batched calls (or runs, for training rows: the per-run setup)
    units: int  # channels solved, updates, env steps, channel x tries
    unit: str
    batch: int  # units per call in the real run
    measure: Callable[[], Cost] = field(repr=False, compare=False, default=None)
    extra: dict = field(default_factory=dict)  # further counts for the table (frames, gradient updates ...)


@dataclass
class Part:
    figure: str
    part: int
    panel: str
    curve: str
    method: str
    work: list[Work]


# ---- counting ------------------------------------------------------------------------------------------------
def _setting(cfg: DictConfig) -> dict:
    from ..channel.config import as_scenario_config

    sc = as_scenario_config(cfg.scenario)
    out = {"scenario": sc.name, "M": sc.antennas, "K": sc.users, "N_i": sc.ris_elements, "I": sc.num_hops}
    if float(cfg.get("rician_k", 1.0)) != 1.0:
        out["K_r"] = float(cfg.rician_k)
    if sc.phase_bits:
        out["b"] = sc.phase_bits
    if sc.ris_amplitude != "ideal":
        out["amplitude"] = sc.ris_amplitude
    if sc.subcarriers > 1:
        out["S"] = sc.subcarriers
    csi = cfg.get("csi")
    if csi is not None and float(csi.get("nmse", 0.0) or 0.0) > 0:
        out["csi_nmse"] = float(csi.nmse)
    return out


def _text(d: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in d.items())


def _key(*items) -> str:
    return json.dumps(items, sort_keys=True, default=str)


def _mid(distances: list[float]) -> float:
    ds = sorted(float(d) for d in distances)
    return ds[(len(ds) - 1) // 2] if ds else 10.0


def figure_parts(name: str, scale: str, cli_overrides: list[str] = (), est: "Estimator | None" = None) -> list[Part]:
    """Every (panel, curve) part of figure ``name`` at ``scale`` with its counted work (``est``: where the work's
    measurement functions come from; None -> counts only)."""
    if scale not in SCALES:
        raise ValueError(f"scale: expected one of {list(SCALES)}, got {scale!r}")
    est = est or Estimator(measure=False)
    t0 = time.perf_counter()
    plan = runner.figure_plan(name, scale, list(cli_overrides))
    est.compose_s = (time.perf_counter() - t0) / 2  # the plan composes the figure twice
    fig = plan.cfg.figure
    n = int(fig.num_channels)
    parts = []
    # the figure's own composition (compose_figure, figure_meta, the scenario plots' panels, policy_meta)
    n_panels = len({t.panel.label for t in plan.tasks})
    has_policy = any(t.curve.method == runner.POLICY for t in plan.tasks)
    parts.append(Part(name, -1, "(figure)", "(composition)", "", [compose_work(2 + 2 * n_panels + 2 * has_policy, est)]))
    if fig.kind == "wideband":
        return parts + wideband_parts(name, plan, est)
    if fig.kind == "raytraced":  # its cost is the ray trace (docs/channel-sets.md), not solver calls
        raise ValueError(f"estimate: {name} is not estimated (kind raytraced: the trace dominates; measured here "
                         "~8 min cold at quick scale, ~30 s from the cache)")
    if fig.kind == "routing":
        return parts + routing_parts(name, plan, est)
    for task in plan.tasks:
        curve = task.curve
        work: list[Work] = []
        if fig.kind == "distance":
            pcfg = runner.compose(task.overrides)
            if curve.method == runner.POLICY:
                work += policy_work(runner.compose(task.policy_overrides), pcfg, n, runner.policy_distance(fig, pcfg),
                                    len(task.distances), est, d_range=runner.policy_distance_range(fig))
            elif curve.method == "drl":
                dcfg = runner.compose(task.drl_overrides)
                for d in task.distances:
                    work += online_work(dcfg, n, runs=1, distance=d, est=est)
            else:
                work.append(solve_work(curve.method, pcfg, fig, task.distances, est))
        else:
            if curve.method != "drl":
                raise ValueError(f"{fig.name}: kind {fig.kind!r} needs method=drl curves, got {curve.method!r}")
            work += online_work(runner.compose(task.drl_overrides), n, runs=len(fig.seeds), distance=None, est=est)
        n_comp = 1 + (curve.method == runner.POLICY) + (len(task.distances) if curve.method == "drl" else 0)
        work.append(compose_work(n_comp, est))
        parts.append(Part(name, task.part, task.panel.label, curve.label, str(curve.method), work))
    return parts


def compose_work(calls: int, est: "Estimator") -> Work:
    """Hydra compositions of the run (each part's config, a policy's, the figure's own); timed while counting."""
    return Work("compose", "Hydra composition", _key("compose"), calls=calls, units=0, unit="compose", batch=1,
                measure=lambda: Cost(est.compose_s, 0.0, "timed while counting"))


def solve_work(scheme: str, pcfg: DictConfig, fig, distances: list[float], est: "Estimator") -> Work:
    options = OmegaConf.to_container(fig.solver_options, resolve=True) if fig.solver_options else {}
    opts = dict(options.get(scheme, {}) or {})
    setting = _setting(pcfg)
    n = int(fig.num_channels)
    d = _mid(distances)
    key = _key("solve", scheme, setting, opts, float(pcfg.tx_power_w), float(pcfg.rician_k), n)
    return Work("solve", f"{scheme} {_text(setting)} {json.dumps(opts) if opts else ''}".strip(), key,
                calls=len(distances), units=n * len(distances), unit="channel", batch=n,
                measure=lambda: est.measure_solve(scheme, pcfg, options, d, n))


def policy_work(tcfg: DictConfig, pcfg: DictConfig, n: int, d_train: float, eval_calls: int,
                est: "Estimator", d_range: list[float] | None = None) -> list[Work]:
    """A ``method: policy`` curve: one held-out training run of ``tcfg`` at ``d_train`` or over ``d_range`` (its
    own evaluation on ``n`` channels at ``d_train``), then its single action on ``n`` channels ``eval_calls``
    times (every distance: :func:`ris_thz.experiments.runner.run_distance`; every point: the wideband figure)."""
    from ..config import effective_config

    tc = effective_config(runner.train_config(tcfg, {
        "mode": "heldout", "seed": int(pcfg.seed), "distance": d_train, "distance_range": d_range,
        "budget.eval_channels": n, "budget.eval_refine_steps": 1, "eval_schemes": []}))
    updates = int(tc.budget.episodes) * int(tc.budget.episode_steps)
    B = int(tc.num_envs)
    setting = _setting(tc)
    net = OmegaConf.to_container(tc.network, resolve=True)
    what = f"{tc.agent.name} {net.get('name', net.get('kind'))} B={B} {_text(setting)}"
    key = _key("policy", setting, OmegaConf.to_container(tc.agent, resolve=True), net,
               OmegaConf.to_container(tc.env, resolve=True), B, n, float(tc.tx_power_w), d_range)
    cost = lambda: est.measure_policy(tcfg, pcfg, d_train, n, key, d_range)  # one measurement for the three rows
    rows = [Work("policy_train", what, key + "#train", calls=1, units=updates, unit="update", batch=B,
                 measure=lambda: cost()["train"], extra={"channels_drawn": updates * B}),
            Work("policy_eval", f"single action, {_text(setting)}", key + "#eval", calls=1 + eval_calls,
                 units=n * (1 + eval_calls), unit="channel", batch=n, measure=lambda: cost()["eval"])]
    iters = int(tc.budget.eval_polish_iters)
    if iters > 0 and setting["I"] > 0 and "S" not in setting:  # a wideband run (S > 1) polishes nothing
        rows.append(Work("polish", f"{tc.budget.eval_polish_solver} x{iters} from policy + random start, "
                         f"{_text(setting)}", key + "#polish", calls=1, units=n, unit="channel", batch=n,
                         measure=lambda: cost()["polish"]))
    return rows


def online_work(pcfg: DictConfig, n: int, *, runs: int, distance: float | None, est: "Estimator") -> list[Work]:
    """``runs`` online DDPG runs (:func:`ris_thz.experiments.runner.run_drl`) of ``pcfg`` on ``n`` channels."""
    from ..config import effective_config

    extra: dict[str, Any] = {"seed": int(pcfg.seed), "budget.eval_channels": n, "eval_schemes": []}
    if distance is not None:
        extra["distance"] = float(distance)
    tc = effective_config(runner.train_config(pcfg, extra))
    steps = int(tc.budget.episodes) * int(tc.budget.episode_steps)
    B = int(tc.num_envs)
    random_steps = min(steps, math.ceil(int(tc.budget.init_random_frames) / B))
    ups = int(tc.agent.get("updates_per_batch", 1))
    setting = _setting(tc)
    net = OmegaConf.to_container(tc.network, resolve=True)
    hidden = net.get("actor_hidden", net.get("hidden"))
    what = f"{tc.agent.name} {tc.agent.algorithm} B={B} hidden={hidden} {_text(setting)}"
    agent = OmegaConf.to_container(tc.agent, resolve=True)
    for k in ("actor_lr", "critic_lr", "lr", "min_lr"):  # the learning rate does not change the cost
        agent.pop(k, None)
    key = _key("online", setting, agent, net, OmegaConf.to_container(tc.env, resolve=True), B)  # P_t: same work
    cost = lambda: est.measure_online(pcfg, tc, n, distance, key)
    rows = [Work("online_train", what, key + "#train", calls=runs, units=runs * steps, unit="env step", batch=B,
                 measure=lambda: cost()["train"],
                 extra={"frames": runs * steps * B, "gradient_updates": runs * max(0, steps - random_steps) * ups,
                        "checkpoints": runs * (steps // max(1, int(tc.budget.checkpoint_interval)))})]
    saves = runs * max(0, steps // max(1, int(tc.budget.checkpoint_interval)) - 1)  # the last one is in the setup
    if saves:
        rows.append(Work("checkpoint", f"checkpoint.pt + replay.pt every {int(tc.budget.checkpoint_interval)} steps",
                         key + "#ckpt", calls=saves, units=0, unit="save", batch=1, measure=lambda: cost()["ckpt"]))
    if setting["I"] > 0 and steps > 0:
        from ..training.run import search_precoder

        rows.append(Work("random_search", f"random search, {steps} tries, precoder={search_precoder(tc)}",
                         key + "#rs", calls=runs, units=runs * steps * n, unit="channel-try", batch=n,
                         measure=lambda: cost()["rs"]))
        iters = int(tc.budget.eval_polish_iters)
        if iters > 0 and "S" not in setting:  # a wideband run (S > 1) polishes nothing
            rows.append(Work("polish", f"{tc.budget.eval_polish_solver} x{iters} from policy + random start",
                             key + "#polish", calls=runs, units=runs * n, unit="channel", batch=n,
                             measure=lambda: cost()["polish"]))
    return rows


def wideband_parts(name: str, plan, est: "Estimator") -> list[Part]:
    """``fig_wideband``: per panel the centre AO of every point (attributed to the panel's first curve of this
    run) and every curve's design solve per point (:func:`ris_thz.experiments.wideband.run_wideband`)."""
    from . import wideband as wb

    cfg, base, pbase = plan.cfg, plan.base, plan.pbase
    fig = cfg.figure
    n = int(fig.num_channels)
    parts, seen = [], set()
    for task in plan.tasks:
        part, panel, curve = task.part, task.panel, task.curve
        pcfg = runner.compose(list(base) + list(panel.overrides))
        ps = wb.settings(pcfg.figure)
        pts = wb.points(ps)
        setting = _setting(pcfg)
        groups: dict[int, int] = {}
        for _, _, n_i, _ in pts:
            groups[int(setting["N_i"] if n_i is None else n_i)] = groups.get(
                int(setting["N_i"] if n_i is None else n_i), 0) + 1
        work = []
        if curve.method == runner.POLICY:  # as ris_thz.experiments.wideband.train_wideband_policy composes it
            # (from the policy base, as the distance figures: the app's scale_overrides size the DDPG MLPs only)
            tcfg = runner.compose(list(pbase) + list(panel.overrides) + list(curve.overrides)
                                  + runner.policy_overrides(fig, cfg.scale)
                                  + [f"subcarriers={int(ps['subcarriers'])}",
                                     f"scenario.bandwidth_hz={float(ps['ref_bandwidth_ghz']) * 1e9!r}"])
            work += policy_work(tcfg, pcfg, n, float(ps["ref_distance"]), groups.get(int(setting["N_i"]), 0), est)
            groups = {}  # evaluated only on the points of the panel's N_i (counted above)
        for n_i, count in groups.items():
            s = dict(setting, N_i=n_i, S=int(ps["subcarriers"]))
            if panel.label not in seen:
                work.append(Work("wideband", f"centre ao {_text(s)}", _key("wb", "centre", s, ps, n), calls=count,
                                 units=count * n, unit="channel", batch=n,
                                 measure=lambda n_i=n_i, c=pcfg, p=ps: est.measure_wideband(c, p, None, n_i, n)))
            work.append(Work("wideband", f"{curve.method} {_text(s)}", _key("wb", curve.method, s, ps, n),
                             calls=count, units=count * n, unit="channel", batch=n,
                             measure=lambda n_i=n_i, m=str(curve.method), c=pcfg, p=ps: est.measure_wideband(
                                 c, p, m, n_i, n)))
        work.append(compose_work((panel.label not in seen) + (curve.method == runner.POLICY), est))
        seen.add(panel.label)
        parts.append(Part(name, part, panel.label, curve.label, str(curve.method), work))
    return parts


def routing_parts(name: str, plan, est: "Estimator") -> list[Part]:
    """``fig_routing``: per curve one solve of its scheme on ``figure.num_channels`` channels at every R
    (:func:`ris_thz.experiments.routing.run_routing_figure`); no work for the learned curve without a learner."""
    from . import routing as rt

    fig = plan.cfg.figure
    s = rt.settings(fig)
    n = int(fig.num_channels)
    options = OmegaConf.to_container(fig.solver_options, resolve=True) if fig.solver_options else {}
    parts = []
    for task in plan.tasks:
        curve = task.curve
        work: list[Work] = []
        if curve.method != rt.LEARNED or s["learner"]:
            pcfg = runner.compose(task.overrides)
            opts = dict(options.get(str(curve.method), {}) or {})
            setting = {k: v for k, v in _setting(pcfg).items() if k != "I"}  # a network reads R, not I
            for R in s["num_ris"]:
                key = _key("routing", str(curve.method), setting, R, opts, float(pcfg.tx_power_w), n)
                work.append(Work("solve", f"{curve.method} R={R} {_text(setting)} {json.dumps(opts) if opts else ''}"
                                 .strip(), key, calls=1, units=n, unit="channel", batch=n,
                                 measure=lambda R=R, m=str(curve.method), c=pcfg, o=opts: est.measure_routing(
                                     c, m, R, o, n)))
            work.append(compose_work(1, est))
        parts.append(Part(name, task.part, task.panel.label, curve.label, str(curve.method), work))
    return parts


# ---- measuring -----------------------------------------------------------------------------------------------
def _remove(*dirs: Path) -> None:
    import shutil

    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)


def _median_step(elapsed: list[float]) -> float:
    """Median time between consecutive metrics rows (robust to a hiccup of the shared machine)."""
    d = sorted(b - a for a, b in zip(elapsed, elapsed[1:]))
    return d[len(d) // 2] if d else 0.0


def _timed(fn: Callable[[], Any], device) -> float:
    t0 = time.perf_counter()
    fn()
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    return time.perf_counter() - t0


def fit_sizes(run: Callable[[int], float], n_real: int, *, first: int = 2, growth: int = 4,
              cap_s: float = MEASURE_CAP_S) -> Cost:
    """Time ``run(b)`` (seconds of one batched call of b units) at growing b up to ``n_real`` or until a call
    takes about ``cap_s`` / growth; the last two sizes fit per_call + b x per_unit (one size: per unit only)."""
    t_total = time.perf_counter()
    b = max(1, min(first, n_real))
    run(b) if b == 1 else run(1)  # warm-up (lazy init, caches); not recorded
    pts: list[tuple[int, float]] = []
    while True:
        pts.append((b, run(b)))
        if b >= n_real or pts[-1][1] * growth > cap_s:
            break
        b = min(n_real, b * growth)
    spent = time.perf_counter() - t_total
    (b2, t2) = pts[-1]
    if b2 >= n_real:
        return Cost(t2, 0.0, f"measured at the real size {b2}", spent)
    if len(pts) >= 2:
        b1, t1 = pts[-2]
        slope = (t2 - t1) / (b2 - b1)
        if slope > 0 and t2 - slope * b2 >= 0:
            return Cost(t2 - slope * b2, slope, f"fit sizes {b1},{b2} of {n_real}", spent)
        return Cost(0.0, t2 / b2, f"sizes {b1},{b2} of {n_real} (no fit: per unit at {b2})", spent)
    return Cost(0.0, t2 / b2, f"1 size: {b2} of {n_real} (upper bound)", spent)


class Estimator:
    """Counts every figure's work and (``measure=True``) its unit costs, cached by setting."""

    def __init__(self, measure: bool = True, cap_s: float = MEASURE_CAP_S, log=None):
        self.measure, self.cap_s = measure, cap_s
        self.cache: dict[str, Any] = {}
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self._tmp = None
        self.warm: set[str] = set()
        self.compose_s = 0.0  # seconds of one Hydra composition here (timed while counting)

    def tmpdir(self) -> Path:
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="ris_thz_estimate_")
        return Path(self._tmp.name)

    def close(self) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def cost(self, w: Work) -> Cost | None:
        if not self.measure or w.measure is None:
            return None
        if w.key not in self.cache:
            self.log(f"  measuring {w.kind}: {w.what[:100]}")
            try:
                self.cache[w.key] = w.measure()
            except Exception as err:  # one setting that cannot be measured must not cost the whole estimate
                msg = " ".join(f"{type(err).__name__}: {err}".split())[:200]
                self.log(f"  measurement failed ({msg}): this row is left out of the totals")
                self.cache[w.key] = Cost(math.nan, math.nan, f"measurement failed: {msg}")
        return self.cache[w.key]

    def _once(self, key: str, fn: Callable[[], Any]):
        if key not in self.cache:
            self.cache[key] = fn()
        return self.cache[key]

    # -- classical schemes
    def measure_solve(self, scheme: str, pcfg: DictConfig, options: dict, distance: float, n: int) -> Cost:
        from ..channel import tx_power_w
        from ..channel.config import as_scenario_config
        from ..config import resolve_device
        from ..evaluation import heldout_channels, heldout_seed, run_schemes

        device = resolve_device(pcfg.device)
        sc = dataclasses.replace(as_scenario_config(pcfg.scenario), distance_m=float(distance))
        seed = heldout_seed(pcfg)

        def run(b: int) -> float:  # the channel draw of that distance, its CSI estimate, the solve
            def call():
                channels = heldout_channels(sc, b, seed, device)
                estimates = runner.csi_estimates(pcfg, channels, seed)
                run_schemes(channels, [scheme], power=tx_power_w(sc), bandwidth_hz=sc.bandwidth_hz,
                            solver_options=options, seed=seed, distance_m=distance, estimates=estimates,
                            csi=pcfg.get("csi"))

            return _timed(call, device)

        return fit_sizes(run, n, cap_s=self.cap_s)

    def _warm_timed(self, kind: str, out: Path, run: Callable[[Path], Any]) -> tuple[float, list[dict]]:
        """(wall s, metrics.csv rows) of ``run(out)``; the process's first run of each ``kind`` goes once to a
        throw-away dir first (it pays one-off costs: imports, lazy initialisation)."""
        if kind not in self.warm:
            run(out.with_name(out.name + "_warm"))
            self.warm.add(kind)
        t0 = time.perf_counter()
        run(out)
        return time.perf_counter() - t0, runner.read_csv(out / "metrics.csv")

    # -- held-out policies
    def measure_policy(self, tcfg: DictConfig, pcfg: DictConfig, d_train: float, n: int, key: str,
                       d_range: list[float] | None = None) -> dict:
        return self._once(key + "#policy", lambda: self._measure_policy(tcfg, pcfg, d_train, n, d_range))

    def _measure_policy(self, tcfg, pcfg, d_train, n, d_range=None) -> dict:
        from ..channel import tx_power_w
        from ..channel.config import as_scenario_config
        from ..config import resolve_device
        from ..evaluation import heldout_channels, heldout_seed
        from ..evaluation.summary import refinement
        from ..training import evaluate_policy

        device = resolve_device(tcfg.device)
        k = POLICY_UPDATES
        n_s = min(n, 4)
        cfg = copy.deepcopy(tcfg)
        with open_dict(cfg):
            cfg.budget.episodes, cfg.budget.episode_steps, cfg.budget.max_seconds = 1, k, None
            cfg.budget.checkpoint_interval = 10**9
        out = self.tmpdir() / f"policy{len(self.cache)}"
        wall, rows = self._warm_timed("policy", out, lambda d: runner.train_policy(
            cfg, d, distance=d_train, seed=int(pcfg.seed), num_channels=n_s, distance_range=d_range))
        per_update = _median_step([r["elapsed_s"] for r in rows])
        loop = rows[-1]["elapsed_s"]
        sc = dataclasses.replace(as_scenario_config(cfg.scenario), distance_m=float(d_train))
        seed = heldout_seed(pcfg)
        power = tx_power_w(sc)
        phases_of = {}

        def run_eval(b: int) -> float:  # a distance's channel draw, its CSI estimate, the single action
            t = time.perf_counter()
            channels = heldout_channels(sc, b, seed, device)
            estimates = runner.csi_estimates(pcfg, channels, seed)
            phases_of[b] = (channels, evaluate_policy(out, channels, refine_steps=1, noise_sigma=0.0, device=device,
                                                      estimates=estimates)[2], estimates)
            return time.perf_counter() - t

        ev = fit_sizes(run_eval, n, cap_s=self.cap_s)
        solver, iters = str(cfg.budget.eval_polish_solver), int(cfg.budget.eval_polish_iters)

        def run_polish(b: int) -> float:
            channels, phases, estimates = phases_of.get(b) or (None, None, None)
            if channels is None:
                run_eval(b)
                channels, phases, estimates = phases_of[b]
            return _timed(lambda: refinement(channels, phases, solver=solver, iters=iters, power=power, seed=seed,
                                             estimates=estimates), device)

        try:
            pol = fit_sizes(run_polish, n, cap_s=self.cap_s) if iters > 0 else Cost(0.0, 0.0, "off")
        except Exception as err:  # e.g. a wideband policy's phases against the band rows
            msg = " ".join(f"{type(err).__name__}: {err}".split())[:200]
            self.log(f"  polish measurement failed ({msg}): left out of the totals")
            pol = Cost(math.nan, math.nan, f"measurement failed: {msg}")
        # per-run setup: the run's wall time minus its loop and its own evaluation / polish at n_s channels
        pol_s = 0.0 if math.isnan(pol.per_call) else pol.per_call + pol.per_unit * n_s
        setup = max(0.0, wall - loop - (ev.per_call + ev.per_unit * n_s) - pol_s)
        _remove(out, out.with_name(out.name + "_warm"))  # measured runs can be GBs (replay buffers)
        return {"train": Cost(setup, per_update, f"median of {k - 1} updates (warm-up excluded), setup {setup:.1f} s", wall),
                "eval": ev, "polish": pol}

    # -- online DDPG runs
    def measure_online(self, pcfg: DictConfig, tc: DictConfig, n: int, distance, key: str) -> dict:
        return self._once(key + "#online", lambda: self._measure_online(pcfg, tc, n, distance))

    def _measure_online(self, pcfg, tc, n, distance) -> dict:
        from ..channel import tx_power_w
        from ..channel.config import as_scenario_config
        from ..config import resolve_device
        from ..evaluation import heldout_channels, heldout_seed
        from ..evaluation.summary import random_search, refinement
        from ..training.run import search_precoder

        device = resolve_device(tc.device)
        B = int(tc.num_envs)
        warm = max(int(tc.agent.get("batch_size", 1)), 1)
        random_steps = math.ceil(warm / B)  # updates need frames >= init_random_frames and a full minibatch
        k = random_steps + 1 + ONLINE_STEPS
        cfg = copy.deepcopy(pcfg)
        with open_dict(cfg):
            cfg.budget.episodes, cfg.budget.episode_steps, cfg.budget.max_seconds = 1, k, None
            cfg.budget.init_random_frames = warm
            cfg.budget.checkpoint_interval = 10**9
            cfg.logger.log_interval = 1
        out = self.tmpdir() / f"online{len(self.cache)}"
        wall, rows = self._warm_timed("online", out, lambda d: runner.run_drl(
            cfg, d, distance=distance, seed=int(pcfg.seed), num_channels=n))
        first = random_steps + 1  # rows[i] is step i + 1: the first update step is a warm-up
        per_step = _median_step([r["elapsed_s"] for r in rows[first - 1:]])
        loop = rows[-1]["elapsed_s"]
        sc = as_scenario_config(tc.scenario)
        seed = heldout_seed(tc)
        channels = heldout_channels(sc, n, seed, device)
        estimates = runner.csi_estimates(tc, channels, seed)
        precoder, power = search_precoder(tc), tx_power_w(sc)
        out_c: dict[str, Cost] = {}
        if sc.num_hops > 0:
            t64 = _timed(lambda: random_search(channels, 64, power=power, seed=seed + 1, precoder=precoder,
                                               estimates=estimates), device)
            t128 = _timed(lambda: random_search(channels, 128, power=power, seed=seed + 1, precoder=precoder,
                                                estimates=estimates), device)
            per_try = max(t128 - t64, t128 / 2) / 64.0
            out_c["rs"] = Cost(0.0, per_try / n, f"64 and 128 tries on {n} channels", t64 + t128)
            solver, iters = str(tc.budget.eval_polish_solver), int(tc.budget.eval_polish_iters)
            if iters > 0:
                from ..beamforming.base import ones_phases

                def run_polish(b: int) -> float:  # the policy's phases stand in as theta = 1 (same work)
                    ch = channels[:b]
                    est = None if estimates is None else estimates[:b]
                    phases = ones_phases(b, [sc.ris_elements] * sc.num_hops, ch.w.dtype, device)
                    return _timed(lambda: refinement(ch, phases, solver=solver, iters=iters, power=power,
                                                     seed=seed, estimates=est), device)

                out_c["polish"] = fit_sizes(run_polish, n, cap_s=self.cap_s)
        from ..checkpoint import CHECKPOINT_NAME
        from ..training.resume import REPLAY_NAME

        def resave(f: Path) -> float:  # a file of the measured run, written again
            if not f.is_file():
                return 0.0
            obj = torch.load(f, map_location="cpu", weights_only=False)
            t0 = time.perf_counter()
            torch.save(obj, out / (f.name + ".again"))
            return time.perf_counter() - t0

        # a periodic checkpoint: checkpoint.pt as measured, replay.pt scaled from the measured run's frames to a
        # full buffer (agent.buffer_size frames; not saved above budget.checkpoint_replay_max_gib)
        t_ckpt, t_rep = resave(out / CHECKPOINT_NAME), resave(out / REPLAY_NAME)
        rep_bytes = (out / REPLAY_NAME).stat().st_size if (out / REPLAY_NAME).is_file() else 0
        frames = k * B
        full = rep_bytes / max(1, frames) * int(tc.agent.get("buffer_size", frames))
        max_gib = float(tc.budget.get("checkpoint_replay_max_gib", float("inf")))
        t_full = 0.0 if (max_gib <= 0 or full > max_gib * 2**30 or not rep_bytes) else t_rep * full / rep_bytes
        out_c["ckpt"] = Cost(t_ckpt + t_full, 0.0, f"checkpoint.pt re-saved + replay.pt scaled to a full buffer "
                             f"({full / 2**30:.2f} GiB{', not saved' if not t_full else ''})", t_ckpt + t_rep)
        rs_k = (out_c["rs"].per_unit * k * n) if "rs" in out_c else 0.0
        pol_n = (out_c["polish"].per_call + out_c["polish"].per_unit * n) if "polish" in out_c else 0.0
        setup = max(0.0, wall - loop - rs_k - pol_n)
        _remove(out, out.with_name(out.name + "_warm"))  # measured runs can be GBs (replay buffers)
        out_c["train"] = Cost(setup, per_step, f"median of {ONLINE_STEPS} update steps (warm-up excluded), setup {setup:.1f} s",
                              wall)
        return out_c

    # -- fig_wideband
    def measure_wideband(self, pcfg: DictConfig, ps: dict, method: str | None, n_i: int, n: int) -> Cost:
        """A (panel, N_i) point at ``ref_bandwidth_ghz`` / ``ref_distance``: the centre AO (``method`` None) or a
        design's :func:`solve_wideband` (as :func:`ris_thz.experiments.wideband.run_wideband` calls them)."""
        from ..beamforming import solve
        from ..beamforming.wideband import solve_wideband
        from ..channel import as_scenario_config, make_generator, tx_power_w
        from ..channel.wideband import sample_wideband
        from . import wideband as wb

        fig = pcfg.figure
        sc0 = as_scenario_config(pcfg.scenario)
        sc = dataclasses.replace(sc0, bandwidth_hz=float(ps["ref_bandwidth_ghz"]) * 1e9,
                                 subcarriers=int(ps["subcarriers"]), distance_m=float(ps["ref_distance"]),
                                 ris_elements=n_i, ris_rows=sc0.ris_rows if n_i == sc0.ris_elements else None)
        seed0 = int(pcfg.seed) + int(pcfg.budget.eval_seed_offset)
        options = OmegaConf.to_container(fig.solver_options, resolve=True) if fig.get("solver_options") else {}
        ao_options = dict(options.get("ao", {}) or {})
        power = tx_power_w(sc)

        def run(b: int) -> float:
            band, centre = sample_wideband(sc, b, generator=make_generator(seed0))
            t0 = time.perf_counter()
            centre_bf = solve("ao", centre, power=power, seed=seed0, **ao_options)
            t_centre = time.perf_counter() - t0
            if method is None:
                return t_centre
            opts = dict(options.get(method, ao_options) or {})
            t0 = time.perf_counter()
            solve_wideband(band, centre, power=power, seed=seed0, centre_bf=centre_bf,
                           ao_options=opts if method == "per_subcarrier" else ao_options,
                           wideband_iters=int(ps["wideband_iters"]), wmmse_iters=int(ps["wmmse_iters"]),
                           **({"extra_starts": tuple(int(x) for x in ps["extra_starts"])} if method == "wideband"
                              else {}), **wb.METHODS[method])
            return time.perf_counter() - t0

        return fit_sizes(run, n, cap_s=self.cap_s)


    # -- fig_routing
    def measure_routing(self, pcfg: DictConfig, method: str, num_ris: int, options: dict, n: int) -> Cost:
        """A routing curve's scheme at R = ``num_ris``: the held-out draw and the per-user rows, as
        :func:`ris_thz.experiments.routing.run_routing_figure` computes them."""
        from ..channel.config import as_scenario_config
        from ..config import resolve_device
        from ..evaluation import heldout_channels, heldout_seed
        from . import routing as rt

        device = resolve_device(pcfg.device)
        sc = rt.with_ris(as_scenario_config(pcfg.scenario), num_ris)
        seed = heldout_seed(pcfg)

        def run(b: int) -> float:
            return _timed(lambda: rt.scheme_rows(heldout_channels(sc, b, seed, device), method, sc, seed, options),
                          device)

        # from the real batch (or 8 of it) up: the cost is per-iteration overhead, nearly flat in the batch, so a
        # sample of 2 channels scaled by n / 2 would overstate it several fold
        return fit_sizes(run, n, first=min(n, 8), cap_s=self.cap_s)


# ---- the table -----------------------------------------------------------------------------------------------
ROW_FIELDS = ["figure", "part", "panel", "curve", "kind", "what", "calls", "units", "unit", "batch", "per_call_s",
              "per_unit_s", "basis", "seconds", "hours", "extra"]


def estimate_figures(names: list[str], scale: str, cli_overrides: list[str] = (), *, mode: str = "measure",
                     est: Estimator | None = None) -> dict:
    """Rows (one per work item), per-figure and total hours (None in counts mode)."""
    if mode not in MODES:
        raise ValueError(f"estimate: expected one of {list(MODES)}, got {mode!r}")
    est = est or Estimator(measure=mode == "measure")
    rows, figures = [], {}
    t0 = time.perf_counter()
    try:
        for name in names:
            est.log(f"{name}: counting" + (" and measuring" if est.measure else ""))
            total, failed = 0.0, 0
            for part in figure_parts(name, scale, cli_overrides, est):
                for w in part.work:
                    c = est.cost(w)
                    sec = None if c is None else w.calls * c.per_call + (w.units * c.per_unit if w.units else 0.0)
                    if sec is not None and math.isnan(sec):
                        sec, failed = None, failed + 1
                    total += sec or 0.0
                    rows.append({"figure": name, "part": part.part, "panel": part.panel, "curve": part.curve,
                                 "kind": w.kind, "what": w.what, "calls": w.calls, "units": w.units, "unit": w.unit,
                                 "batch": w.batch, "per_call_s": _num(None if c is None else c.per_call),
                                 "per_unit_s": _num(None if c is None else c.per_unit), "basis": "" if c is None else c.basis,
                                 "seconds": sec, "hours": None if sec is None else sec / 3600,
                                 "extra": json.dumps(w.extra) if w.extra else ""})
            figures[name] = {"parts": len({r["part"] for r in rows if r["figure"] == name and r["part"] >= 0}),
                             "hours": total / 3600 if est.measure else None, "unmeasured_rows": failed}
    finally:
        est.close()
    return {"scale": scale, "mode": mode, "overrides": list(cli_overrides), "rows": rows, "figures": figures,
            "total_hours": sum(f["hours"] for f in figures.values()) if est.measure else None,
            "measure_seconds": time.perf_counter() - t0, "threads": torch.get_num_threads(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None, "notes": NOTES}


def _num(x: float | None) -> float | None:
    return None if x is None or math.isnan(x) else x


def _fmt_s(sec: float | None) -> str:
    if sec is None:
        return "-"
    if sec < 120:
        return f"{sec:.1f} s"
    if sec < 7200:
        return f"{sec / 60:.1f} min"
    return f"{sec / 3600:,.1f} h"


def format_table(result: dict) -> str:
    """Per figure: every kind of work summed over its parts (counts, unit cost, estimated time), then totals."""
    lines = [f"# wall-time estimate, scale={result['scale']} ({result['mode']}; torch threads "
             f"{result['threads']}, load {', '.join(f'{x:.2f}' for x in result['load_average'] or [])})"]
    for name, info in result["figures"].items():
        rows = [r for r in result["rows"] if r["figure"] == name]
        miss = f" (+ {info['unmeasured_rows']} rows whose measurement failed)" if info.get("unmeasured_rows") else ""
        lines.append(f"\n## {name}: {info['parts']} parts, estimated "
                     f"{_fmt_s(None if info['hours'] is None else info['hours'] * 3600)}{miss}")
        lines.append(f"{'kind':<14}{'what':<70}{'calls':>8}{'units':>16} {'unit':<12}{'per unit':>12}{'per call':>11}"
                     f"{'time':>12}")
        groups: dict[tuple, dict] = {}
        for r in rows:
            g = groups.setdefault((r["kind"], r["what"]), {"calls": 0, "units": 0, "seconds": None, "r": r})
            g["calls"] += r["calls"]
            g["units"] += r["units"]
            if r["seconds"] is not None:
                g["seconds"] = (g["seconds"] or 0.0) + r["seconds"]
        for (kind, what), g in sorted(groups.items(), key=lambda kv: -(kv[1]["seconds"] or 0.0)):
            r = g["r"]
            pu = "-" if r["per_unit_s"] is None else f"{r['per_unit_s'] * 1e3:.3g} ms"
            pc = "-" if r["per_call_s"] is None else f"{r['per_call_s']:.3g} s"
            lines.append(f"{kind:<14}{what[:69]:<70}{g['calls']:>8}{g['units']:>16,} {r['unit']:<12}{pu:>12}{pc:>11}"
                         f"{_fmt_s(g['seconds']):>12}")
    if result["total_hours"] is not None:
        h = result["total_hours"]
        lines.append(f"\nTOTAL: {_fmt_s(h * 3600)} ({h:,.2f} h = {h / 24:,.1f} days) on this machine; "
                     f"measuring took {result['measure_seconds']:.0f} s")
    lines += ["", *[f"note: {n}" for n in (NOTES if result["mode"] == "measure" else NOTES[:0])]]
    return "\n".join(lines)


def write_estimate(result: dict, out: Path) -> tuple[Path, Path]:
    from ..rundir import write_json_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runner.write_csv(out / "estimate.csv", ROW_FIELDS, result["rows"])
    write_json_atomic(out / "estimate.json", result)
    return out / "estimate.csv", out / "estimate.json"


def run_estimate(names: list[str], scale: str, out: Path, cli_overrides: list[str], value: Any, jobs: int = 1) -> dict:
    """The figures app's ``estimate=true|counts`` hook: count (and measure), print, write the files. With
    ``jobs`` > 1 the total is the wall time of the figures handed to that many workers in the runner's order
    (``total_hours_jobs``)."""
    from .suite import largest_first, makespan

    mode = parse_mode(value)
    if mode is None:
        raise ValueError("estimate: the hook runs only with estimate=true or estimate=counts")
    result = estimate_figures(names, scale, cli_overrides, mode=mode)
    result["jobs"] = jobs
    print(format_table(result))
    if jobs > 1 and result["total_hours"] is not None:
        order = largest_first(names, scale, cli_overrides)
        result["total_hours_jobs"] = makespan([result["figures"][n]["hours"] * 3600 for n in order], jobs) / 3600
        print(f"with jobs={jobs} (one figure per worker, this order: {', '.join(order)}): "
              f"{_fmt_s(result['total_hours_jobs'] * 3600)}; the unit costs were measured with "
              f"{result['threads']} torch thread(s) here, the workers run one each")
    csv_path, json_path = write_estimate(result, out)
    print(f"estimate: {csv_path} {json_path}")
    return result
