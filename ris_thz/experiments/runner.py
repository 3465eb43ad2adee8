"""Run one figure: compose each (panel, curve) config, solve / train, write the CSV behind the figure.

Three figure kinds, three CSVs (the plotting and report code read only these files and ``figure.json``):

* ``distance`` -> ``results.csv``: one row per panel x curve x distance x channel (``throughput_gbps``...).
  Every curve of a (panel, curve) setting sees the same seeded channels per distance:
  :func:`ris_thz.evaluation.heldout_channels` with seed ``seed + budget.eval_seed_offset`` and
  ``figure.num_channels`` draws of the curve's scenario at that distance.
  Classical curves (a scheme name): :func:`ris_thz.evaluation.run_schemes` on them.
  ``method: policy`` curves: ONE ``mode=heldout`` run of :func:`ris_thz.training.run` per (panel, curve), trained
  on fresh channels spread over ``figure.policy.distance_range`` (null: the figure's [min, max] distance, so no
  plotted point is out of distribution; the run's ``distance_range``) with the learner and budget of
  ``figure.policy.overrides`` + ``figure.policy.scales[scale]``, into ``policy/<panel>/<curve>/``; then that
  checkpoint's single deterministic action (:func:`ris_thz.training.evaluate_policy`, ``refine_steps=1``,
  ``noise_sigma=0``) on the channels of *every* distance of ``figure.distances`` (the sizes M, K, I, N_i are the
  training run's; a distance outside the training range is out of distribution for the policy).
  ``method: drl`` curves (the former form, still selectable): one ``mode=online`` run per distance of
  ``figure.drl_distances``; it learns on exactly the same seeded channel set (``budget.eval_channels =
  figure.num_channels``) and its per-channel result is the best feasible action found within the budget
  (``checkpoint.pt``'s tracker).
* ``steps`` -> ``curves.csv``: the training reward curves (``metrics.csv`` of each run), one row per
  panel x curve x seed x step with the instant reward and the running average (paper eq. Prob:Stepsize1).
* ``cdf`` -> ``samples.csv``: the values whose CDF is drawn (the average reward at every step of each run:
  the paper's average_reward(L_i) for L_i = 1..L), one row per panel x curve x seed x step.
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass
import json
import re
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from tqdm.auto import tqdm

from ..channel import tx_power_w
from ..channel.config import as_scenario_config
from ..config import CONF_DIR, TrainConfig, agent_env_keys, resolve_device
from ..evaluation import heldout_channels, heldout_seed, run_schemes, scheme_rows
from ..rundir import write_csv, write_json_atomic, write_text_atomic
from .config import KINDS

CSV_NAMES = {"distance": "results.csv", "steps": "curves.csv", "cdf": "samples.csv", "wideband": "wideband.csv",
             "raytraced": "raytraced.csv",
             "routing": "routing.csv"}
CSV_FIELDS = {
    "distance": ["panel", "curve", "method", "distance_m", "channel", "sum_rate", "throughput_gbps",
                 "solve_time_ms"],
    "steps": ["panel", "curve", "seed", "step", "reward", "average_reward"],
    "cdf": ["panel", "curve", "seed", "step", "average_reward"],
    "wideband": ["panel", "curve", "method", "sweep", "bandwidth_ghz", "ris_elements", "distance_m", "channel",
                 "sum_rate", "throughput_gbps", "solve_time_ms"],  # = ris_thz.experiments.wideband.CSV_FIELDS
    "raytraced": ["panel", "curve", "method", "position", "x_m", "y_m", "z_m", "los", "sum_rate", "throughput_gbps",
                  "solve_time_ms"],  # = ris_thz.experiments.raytraced.CSV_FIELDS
    "routing": ["panel", "curve", "method", "num_ris", "channel", "user", "throughput_gbps", "hops", "route", "x_m",
                "y_m", "distance_m", "solve_time_ms"],  # = ris_thz.experiments.routing.CSV_FIELDS
}
TRAIN_KEYS = tuple(f.name for f in dataclasses.fields(TrainConfig))  # what a DRL run keeps of a figure config


def slug(text: str) -> str:
    """File-name-safe form of a label: ``"K=32, scenario=paper"`` -> ``K-32_scenario-paper``."""
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text.replace("=", "-")).strip("_") or "x"


# ---- curve labels: "<family>, key=value, ..." (e.g. "DRL, N_i=128, K=4", "AO, N_i=128, K=4 (reference)") ----
def family(label: str) -> str:
    """The curve family: the label's first comma-separated field (``"AO, I=2, ..."`` -> ``AO``)."""
    return label.split(",", 1)[0].strip()


def setting(label: str) -> str:
    """The label without its family and a trailing "(reference)": ``"N_i=128, K=4"``."""
    rest = label.split(",", 1)[1] if "," in label else label
    return rest.replace("(reference)", "").strip()


def label_values(label: str) -> dict[str, str]:
    """``key=value`` tokens of a label; chained keys keep the last value (``K_H=K_g=K_w=10`` -> K_H: 10)."""
    out = {}
    for tok in label.replace(",", " ").split():
        if "=" in tok:
            parts = tok.split("=")
            out[parts[0]] = parts[-1]
    return out


# ---- composition -------------------------------------------------------------------------------------
def compose(overrides: list[str]) -> DictConfig:
    """``conf/figures.yaml`` composed with ``overrides`` (works inside and outside a @hydra.main app)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from . import config as _schema  # noqa: F401  (registers figures_schema)

    if GlobalHydra.instance().is_initialized():
        return hydra_compose("figures", overrides=list(overrides))
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return hydra_compose("figures", overrides=list(overrides))


def compose_figure(name: str, scale: str, cli_overrides: list[str] = ()) -> DictConfig:
    """A figure's config: ``+experiment=name``, then ``budget=<scale>`` and the figure's ``scales[scale]``
    overrides, then the command line's (which therefore win)."""
    base = [f"+experiment={name}", f"scale={scale}"]
    cfg = compose(base + list(cli_overrides))
    if cfg.figure is None:
        raise ValueError(f"experiment {name!r} defines no `figure:` block")
    return compose(base + scale_overrides(cfg, scale, cli_overrides) + list(cli_overrides))


def scale_overrides(cfg: DictConfig, scale: str, cli_overrides, app: bool = True) -> list[str]:
    """``budget=<scale>`` (unless the command line picks a budget), the app's ``scale_overrides[scale]`` (every
    figure; skipped with ``app=False``) and the figure's own ``figure.scales[scale]``, in that order."""
    out = [] if any(o.startswith("budget=") for o in cli_overrides) else [f"budget={scale}"]
    if app:
        out += list(cfg.scale_overrides.get(scale, []))
    return out + list(cfg.figure.scales.get(scale, []))


def policy_base(cfg: DictConfig, name: str, scale: str, cli_overrides) -> list[str]:
    """The overrides a ``method: policy`` training run starts from: the figure's, without the app's
    ``scale_overrides`` (they size the online DDPG runs: MLP widths, a few dozen steps); the policy's learner and
    budget come from ``figure.policy`` (:func:`policy_overrides`)."""
    return ([f"+experiment={name}", f"scale={scale}"] + scale_overrides(cfg, scale, cli_overrides, app=False)
            + list(cli_overrides))


def tasks(fig) -> list[tuple[int, Any, Any]]:
    """The flattened (panel, curve) grid as ``(part index, panel, curve)``; ``figure.part`` selects one."""
    out = [(0, p, c) for p in fig.panels for c in p.curves]
    out = [(i, p, c) for i, (_, p, c) in enumerate(out)]
    if fig.part is not None:
        if not 0 <= fig.part < len(out):
            raise ValueError(f"figure.part: expected 0..{len(out) - 1} for {fig.name}, got {fig.part}")
        out = [out[fig.part]]
    return out


def train_config(cfg: DictConfig, extra: dict[str, Any]) -> DictConfig:
    """The figure config as a :class:`TrainConfig` (figure-only keys dropped, interpolations kept) + ``extra``."""
    keys = [k for k in cfg.keys() if k in TRAIN_KEYS]
    tc = OmegaConf.merge(OmegaConf.structured(TrainConfig), OmegaConf.masked_copy(cfg, keys))
    with open_dict(tc):
        for dotted, value in extra.items():
            OmegaConf.update(tc, dotted, value, merge=False)
    return tc


# ---- CSV helpers (write_csv: ris_thz.rundir) --------------------------------------------------------
def read_csv(path: Path) -> list[dict]:
    """Rows of one of our CSVs with numbers converted back (labels stay strings)."""
    text_fields = {"panel", "curve", "method", "sweep", "route"}  # sweep: fig_wideband's; route: fig_routing's
    with open(path, newline="") as fh:
        return [{k: (v if k in text_fields else float(v)) for k, v in row.items()} for row in csv.DictReader(fh)]


# ---- DRL -------------------------------------------------------------------------------------------
def run_drl(cfg: DictConfig, out_dir: Path, *, distance: float | None, seed: int, num_channels: int) -> dict:
    """One ``mode=online`` training run (the figure's ``drl_overrides`` already applied to ``cfg``).

    Returns ``{"best_sum_rate": [n] per-channel best feasible sum rate, "metrics": metrics.csv rows}``.
    """
    from ..checkpoint import CHECKPOINT_NAME, load_checkpoint
    from ..training import run as train_run

    extra: dict[str, Any] = {"seed": seed, "budget.eval_channels": num_channels, "eval_schemes": []}
    if distance is not None:
        extra["distance"] = float(distance)
    tc = train_config(cfg, extra)
    train_run(tc, out_dir, progress=False)
    state = load_checkpoint(out_dir / CHECKPOINT_NAME)
    best = torch.as_tensor(state["best"]["sum_rate"], dtype=torch.float64).cpu()
    metrics = read_csv(out_dir / "metrics.csv") if (out_dir / "metrics.csv").exists() else []
    return {"best_sum_rate": best, "metrics": metrics}


# ---- held-out policies (method: policy) ---------------------------------------------------------------
POLICY = "policy"  # the curve method: one trained held-out policy per (panel, curve), evaluated at every distance


def policy_overrides(fig, scale: str) -> list[str]:
    """What a policy training run adds to its (panel, curve) config: ``figure.policy.overrides`` (the learner),
    then ``figure.policy.scales[scale]`` (its budget at this scale)."""
    return list(fig.policy.overrides) + list(fig.policy.scales.get(scale, []))


def policy_distance(fig, cfg: DictConfig) -> float:
    """The distance of the policy's own summary (and of its training when it has no range):
    ``figure.policy.distance``, or the config's ``distance`` (10 m) when null."""
    return float(cfg.distance if fig.policy.distance is None else fig.policy.distance)


def policy_distance_range(fig) -> list[float] | None:
    """[lo, hi] m the policy's training channels spread over: ``figure.policy.distance_range``, else the figure's
    [min, max] of ``distances``; None when that is one point (the policy trains at :func:`policy_distance`)."""
    spec = fig.policy.get("distance_range")
    axis = [float(d) for d in (fig.get("distances") or [])]
    lo, hi = (float(spec[0]), float(spec[1])) if spec else ((min(axis), max(axis)) if axis else (0.0, 0.0))
    return [lo, hi] if hi > lo else None


def policy_run_dir(out: Path, panel, curve) -> Path:
    return Path(out) / POLICY / slug(panel.label) / slug(curve.label)


@dataclass(frozen=True)
class Task:
    """One (panel, curve) part of a figure as :func:`run_figure` runs it (and :mod:`.estimate` counts it)."""
    part: int
    panel: Any
    curve: Any
    overrides: list[str]  # its config: the figure's base, then the panel's and the curve's overrides
    distances: list[float]  # distance figures: where it is solved / evaluated (drl: run online); else []
    policy_overrides: list[str] | None  # method policy: its training run's config (from the policy base)
    drl_overrides: list[str] | None  # method drl: its online runs' config (``figure.drl_overrides`` added)


@dataclass(frozen=True)
class FigurePlan:
    """What :func:`run_figure` runs: the figure's config, the overrides every part starts from (``base``; a
    policy's training run: ``pbase``, :func:`policy_base`) and its parts."""
    cfg: DictConfig
    base: list[str]
    pbase: list[str]
    tasks: list[Task]


def figure_plan(name: str, scale: str, cli_overrides: list[str] = ()) -> FigurePlan:
    """The plan of figure ``name`` at ``scale`` (two compositions; the parts' configs are composed by whoever
    runs or counts them). ValueError naming ``figure.kind`` / ``figure.drl_method`` when unknown."""
    cfg = compose_figure(name, scale, cli_overrides)
    fig = cfg.figure
    if fig.kind not in KINDS:
        raise ValueError(f"figure.kind: expected one of {list(KINDS)}, got {fig.kind!r}")
    if fig.drl_method not in (POLICY, "drl"):
        raise ValueError(f"figure.drl_method: expected 'policy' or 'drl', got {fig.drl_method!r}")
    base = [f"+experiment={name}", f"scale={scale}"] + scale_overrides(cfg, scale, cli_overrides) + list(cli_overrides)
    pbase = policy_base(cfg, name, scale, cli_overrides)
    axis = [float(d) for d in fig.distances] if fig.kind == "distance" else []
    drl_axis = [float(d) for d in (fig.drl_distances or fig.distances)] if fig.kind == "distance" else []
    out = []
    for part, panel, curve in tasks(fig):
        own = list(panel.overrides) + list(curve.overrides)
        out.append(Task(part, panel, curve, base + own, drl_axis if curve.method == "drl" else axis,
                        pbase + own + policy_overrides(fig, cfg.scale) if curve.method == POLICY else None,
                        base + own + list(fig.drl_overrides) if curve.method == "drl" else None))
    return FigurePlan(cfg, base, pbase, out)


def train_policy(cfg: DictConfig, out_dir: Path, *, distance: float, seed: int, num_channels: int,
                 distance_range: list[float] | None = None) -> dict:
    """One ``mode=heldout`` training run (fresh channels every update) into ``out_dir``: at ``distance``, or
    with ``distance_range`` = [lo, hi] on channels spread over it.

    Its own held-out evaluation (``summary.json``) is the single action on ``num_channels`` draws of seed
    ``seed + budget.eval_seed_offset`` at ``distance``, i.e. the figure's channels at that distance.
    Returns the run's summary dict.
    """
    from ..training import run as train_run

    extra: dict[str, Any] = {"mode": "heldout", "seed": int(seed), "distance": float(distance),
                             "distance_range": None if distance_range is None else [float(x) for x in distance_range],
                             "budget.eval_channels": int(num_channels), "budget.eval_refine_steps": 1,
                             "eval_schemes": []}
    return train_run(train_config(cfg, extra), out_dir, progress=False)


def csi_estimates(cfg: DictConfig, channels, seed: int):
    """The BS's estimate of a curve's channel set under its ``csi`` (``csi_nmse=`` in the panel / curve
    overrides; :func:`ris_thz.channel.csi.estimate_or_none` with the set's seed); None with perfect CSI."""
    from ..channel.csi import estimate_or_none

    return estimate_or_none(channels, cfg.get("csi"), seed)


# ---- the three kinds --------------------------------------------------------------------------------
def run_distance(plan: FigurePlan, out: Path, bar) -> list[dict]:
    """results.csv rows of a distance figure (:func:`figure_plan`)."""
    cfg = plan.cfg
    fig = cfg.figure
    device = resolve_device(cfg.device)
    rows: list[dict] = []
    options = OmegaConf.to_container(fig.solver_options, resolve=True) if fig.solver_options else {}
    for task in plan.tasks:
        panel, curve = task.panel, task.curve
        pcfg = compose(task.overrides)
        save_point_config(out, panel, curve, pcfg)
        scenario = as_scenario_config(pcfg.scenario)
        channel_seed = heldout_seed(pcfg)  # every curve's channel set (and the online DRL runs')
        if curve.method == POLICY:  # trained once, then evaluated at every distance below
            run_dir = policy_run_dir(out, panel, curve)
            d_train, d_range = policy_distance(fig, pcfg), policy_distance_range(fig)
            where = f"over d={d_range[0]:g}-{d_range[1]:g} m" if d_range else f"at d={d_train:g} m"
            bar.set_postfix_str(f"{panel.label[:30]} | {curve.label[:28]} | training {where}")
            train_policy(compose(task.policy_overrides), run_dir, distance=d_train, seed=int(pcfg.seed),
                         num_channels=int(fig.num_channels), distance_range=d_range)
            bar.update(1)
        for d in task.distances:
            bar.set_postfix_str(f"{panel.label[:30]} | {curve.label[:28]} | d={d:g} m")
            sc = dataclasses.replace(scenario, distance_m=d)
            if curve.method == "drl":
                run_dir = out / "drl" / slug(panel.label) / slug(curve.label) / f"d{d:g}"
                t0 = time.perf_counter()
                res = run_drl(compose(task.drl_overrides), run_dir, distance=d,
                              seed=int(pcfg.seed), num_channels=int(fig.num_channels))
                ms = 1e3 * (time.perf_counter() - t0) / int(fig.num_channels)
                rate = res["best_sum_rate"]
                new = scheme_rows("drl", rate, bandwidth_hz=sc.bandwidth_hz, solve_time_ms=ms, distance_m=d)
            else:
                channels = heldout_channels(sc, int(fig.num_channels), channel_seed, device)
                estimates = csi_estimates(pcfg, channels, channel_seed)  # csi_nmse=...: a curve override too
                if curve.method == POLICY:  # its single deterministic action
                    from ..training.policy import policy_rows

                    new = policy_rows(run_dir, channels, label=POLICY, bandwidth_hz=sc.bandwidth_hz, distance_m=d,
                                      refine_steps=1, noise_sigma=0.0, estimates=estimates, csi=pcfg.get("csi"))
                else:
                    new = run_schemes(channels, [curve.method], power=tx_power_w(sc), bandwidth_hz=sc.bandwidth_hz,
                                      solver_options=options, seed=channel_seed, distance_m=d, estimates=estimates,
                                      csi=pcfg.get("csi"))
            for r in new:
                r.update(panel=panel.label, curve=curve.label, method=curve.method)
            rows += new
            bar.update(1)
    return rows


def run_training_curves(plan: FigurePlan, out: Path, bar) -> list[dict]:
    """Reward-vs-step rows (kind ``steps``) or average-reward samples (kind ``cdf``) of every DRL curve."""
    fig = plan.cfg.figure
    rows: list[dict] = []
    for task in plan.tasks:
        panel, curve = task.panel, task.curve
        if curve.method != "drl":
            raise ValueError(f"{fig.name}: kind {fig.kind!r} needs method=drl curves, got {curve.method!r}")
        pcfg = compose(task.drl_overrides)
        save_point_config(out, panel, curve, pcfg)
        for seed in fig.seeds:
            bar.set_postfix_str(f"{curve.label[:40]} | seed {seed}")
            run_dir = out / "drl" / slug(panel.label) / slug(curve.label) / f"seed{seed}"
            res = run_drl(pcfg, run_dir, distance=None, seed=int(seed), num_channels=int(fig.num_channels))
            for m in res["metrics"]:
                rows.append({"panel": panel.label, "curve": curve.label, "seed": int(seed), "step": int(m["step"]),
                             "reward": m["reward"], "average_reward": m["average_reward"]})
            bar.update(1)
    return rows


def count_units(fig) -> int:
    """Progress-bar total: solver / training calls of the figure."""
    if fig.kind == "wideband":
        from .wideband import count_units as wideband_units

        return wideband_units(fig, tasks(fig))
    if fig.kind == "raytraced":
        return len(tasks(fig))
    if fig.kind == "routing":
        from .routing import count_units as routing_units

        return routing_units(fig, tasks(fig))
    n = 0
    for _, _, curve in tasks(fig):
        if fig.kind == "distance":
            n += len(fig.drl_distances or fig.distances) if curve.method == "drl" else len(fig.distances)
            n += int(curve.method == POLICY)  # its one training run
        else:
            n += len(fig.seeds)
    return n


def save_point_config(out: Path, panel, curve, cfg: DictConfig) -> None:
    write_text_atomic(out / "configs" / f"{slug(panel.label)}__{slug(curve.label)}.yaml",
                      OmegaConf.to_yaml(cfg, resolve=True))


def policy_meta(cfg: DictConfig, pbase: list[str]) -> dict | None:
    """The policy curves' training set-up (learner, budget, training distance) for the plot and the report, from
    the figure's first ``method: policy`` curve (every policy curve shares ``figure.policy``); None without one.
    Computed from the configs, not from a run, so that every part of a multirun records the same."""
    from ..config import effective_config

    fig = cfg.figure
    first = next(((p, c) for p in fig.panels for c in p.curves if c.method == POLICY), None)
    if first is None:
        return None
    panel, curve = first
    pcfg = compose(list(pbase) + list(panel.overrides) + list(curve.overrides) + policy_overrides(fig, cfg.scale))
    d_train, d_range = policy_distance(fig, pcfg), policy_distance_range(fig)
    tc = effective_config(train_config(pcfg, {"mode": "heldout", "distance": d_train, "distance_range": d_range}))
    net = OmegaConf.to_container(tc.network, resolve=True)
    return {"distance_m": d_train, "distance_range_m": d_range, "in_grid": d_train in [float(d) for d in fig.distances],
            "mode": "heldout", "agent": str(tc.agent.name), "algorithm": str(tc.agent.algorithm),
            "network": net, "action_mode": str(tc.env.action_mode), "phases_precoder": str(tc.env.phases_precoder),
            "episodes": int(tc.budget.episodes), "episode_steps": int(tc.budget.episode_steps),
            "num_envs": int(tc.num_envs), "seed": int(tc.seed),
            "overrides": policy_overrides(fig, cfg.scale)}


def figure_meta(cfg: DictConfig, wall_s: float, pbase: list[str]) -> dict:
    """What the plot and the report need besides the CSV: the figure spec, the modelling assumptions and the
    policy curves' training set-up (``pbase``: :func:`policy_base`)."""
    fig = OmegaConf.to_container(cfg.figure, resolve=True)
    panels = []
    for panel in cfg.figure.panels:
        pc = compose(list(cfg_overrides(cfg)) + list(panel.overrides))
        sc = as_scenario_config(pc.scenario)
        panels.append({"label": panel.label, "scenario": {
            "name": sc.name, "element_model": sc.element_model, "direct_blockage_db": sc.direct_blockage_db,
            "blockage_probability": sc.blockage_probability, "noise_figure_db": sc.noise_figure_db,
            "placement": sc.placement, "wavefront": sc.wavefront, "small_scale": sc.small_scale,
            "frequency_hz": sc.frequency_hz, "bandwidth_hz": sc.bandwidth_hz}})
    budget = OmegaConf.to_container(cfg.budget, resolve=True)
    return {"figure": fig, "panels": panels, "scale": cfg.scale, "budget": budget,
            "knobs": {k: OmegaConf.select(cfg, k) for k in ("hop", "users", "antennas", "ris_elements",
                                                               "tx_power_w", "rician_k", "lr", "seed")},
            "network": OmegaConf.to_container(cfg.network, resolve=True),
            "env": {**agent_env_keys(cfg), "init": cfg.env.init},
            "agent": {k: cfg.agent[k] for k in ("name", "algorithm", "gamma", "batch_size") if k in cfg.agent},
            "mode": cfg.mode, "wall_s": wall_s, "csv": CSV_NAMES[cfg.figure.kind],
            "policy": policy_meta(cfg, pbase) if cfg.figure.kind == "distance" else None}


def cfg_overrides(cfg: DictConfig) -> list[str]:
    """The overrides a figure config was composed with (stored on it by :func:`run_figure`)."""
    return list(cfg.get("_overrides_", []) or [])


def run_figure(name: str, scale: str, out_root: Path, cli_overrides: list[str] = (), progress: bool = True) -> Path:
    """Compute one figure into ``out_root/<name>/``: its CSV, ``figure.json``, resolved configs, scenario plots.

    Returns the figure directory. Plotting is separate (:mod:`.plotting`), from the files only.
    """
    plan = figure_plan(name, scale, cli_overrides)
    cfg, fig, base, pbase = plan.cfg, plan.cfg.figure, plan.base, plan.pbase
    out = Path(out_root) / name
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    t0 = time.perf_counter()
    with tqdm(total=count_units(fig), desc=name, disable=not progress, dynamic_ncols=True) as bar:
        if fig.kind == "distance":
            rows = run_distance(plan, out, bar)
        elif fig.kind == "raytraced":
            from .raytraced import run_raytraced

            rows = run_raytraced(plan, out, bar, compose=compose, save_point_config=save_point_config,
                                 write_csv=write_csv)
        elif fig.kind == "routing":
            from .routing import run_routing_figure

            rows = run_routing_figure(plan, out, bar, compose, save_point_config)
        else:
            rows = run_training_curves(plan, out, bar) if fig.kind != "wideband" else run_wideband_figure(
                base, cfg, out, bar, pbase)
    wall = time.perf_counter() - t0
    suffix = "" if fig.part is None else f".part{fig.part}"
    write_csv(out / (CSV_NAMES[fig.kind] + suffix), CSV_FIELDS[fig.kind], rows)
    with open_dict(cfg):
        cfg._overrides_ = base
    meta = figure_meta(cfg, wall, pbase)
    write_json_atomic(out / "figure.json", meta)
    if cfg.scenario_plots and fig.kind != "raytraced":  # raytraced: its own top view of the scene
        plot_scenarios(base, cfg, out)
    return out


def run_wideband_figure(base: list[str], cfg: DictConfig, out: Path, bar, pbase: list[str] | None = None
                        ) -> list[dict]:
    """``kind: wideband``: :func:`ris_thz.experiments.wideband.run_wideband` (``method: policy`` curves
    train from ``pbase`` with this module's policy helpers)."""
    from .wideband import run_wideband

    return run_wideband(base, cfg, out, bar, compose=compose, save_point_config=save_point_config,
                        task_list=tasks(cfg.figure), pbase=pbase,
                        policy_helpers=(train_policy, policy_run_dir, policy_overrides))


def plot_scenarios(base: list[str], cfg: DictConfig, out: Path) -> None:
    """A top view per panel, at the figure's largest RIS count and hop number (its first RIS curve); a routing
    figure draws its deployments itself."""
    from ..channel.plot import plot_scenario

    if cfg.figure.kind == "routing":
        return
    for panel in cfg.figure.panels:
        curve = max(panel.curves, key=lambda c: sum(o.startswith("hop=") and o != "hop=0" for o in c.overrides))
        pc = compose(list(base) + list(panel.overrides) + list(curve.overrides))
        sc = as_scenario_config(pc.scenario)
        plot_scenario(sc, out / f"scenario_{slug(panel.label)}.png", seed=0,
                      title=f"{cfg.figure.name}: {panel.label} (I={sc.num_hops}, d={sc.distance_m:g} m)")


def load_figure(fig_dir: Path) -> tuple[dict, list[dict]]:
    """``figure.json`` and the CSV rows of a figure dir (parts of a multirun are concatenated)."""
    fig_dir = Path(fig_dir)
    meta = json.loads((fig_dir / "figure.json").read_text())
    name = meta["csv"]
    files = sorted(fig_dir.glob(name)) + sorted(fig_dir.glob(name + ".part*"))
    if not files:
        raise ValueError(f"{fig_dir}: no {name} to plot")
    rows = [r for f in files for r in read_csv(f)]
    return meta, rows

