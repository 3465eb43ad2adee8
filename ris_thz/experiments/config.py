"""Schema of the figures app (``conf/figures.yaml``) and of one figure (``conf/experiment/fig_*.yaml``).

A figure is a grid of *panels* x *curves*; each panel and each curve is a list of ordinary Hydra overrides
applied on top of the figure's settings (``users=32``, ``scenario=paper_aperture``, ``hop=1`` ...), so every
point of a figure is literally "the figures config + these overrides" and can be reproduced on the command line
of ``ris_thz.train`` / ``ris_thz.evaluate``. A curve's ``method`` is

* a classical scheme name from :mod:`ris_thz.beamforming` (solved by :func:`ris_thz.evaluation.run_schemes`);
* ``policy`` (distance figures): ONE ``mode=heldout`` training run of :func:`ris_thz.training.run` per
  (panel, curve) over ``figure.policy.distance_range`` (default: the figure's distance axis), whose single
  action is then evaluated at every distance;
* ``drl``: ``mode=online`` training runs with the figure's ``drl_overrides`` (distance figures: one per distance
  of ``drl_distances``; steps / cdf figures: one per seed).

The distance figures write their DRL curves as ``method: ${figure.drl_method}``, so ``figure.drl_method=drl``
on the command line brings back the per-distance online runs.

``FiguresConfig`` extends :class:`ris_thz.config.TrainConfig`, so every training key (``agent``, ``budget``,
``env`` ...) is valid here and the DRL runs are the figure config minus the figure-only keys.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from ..config import TrainConfig

KINDS = ("distance", "steps", "cdf", "wideband", "raytraced", "routing")  # wideband, raytraced, routing: ris_thz.experiments.<kind>
SCALES = ("smoke", "quick", "paper")


@dataclass
class CurveSpec:
    """One line of a figure."""

    label: str = MISSING  # legend text (say it when a scheme substitutes another one)
    method: str = MISSING  # a ris_thz.beamforming scheme name, "policy" or "drl"
    overrides: list[str] = field(default_factory=list)  # Hydra overrides, e.g. [hop=1]


@dataclass
class PanelSpec:
    """One subplot: a setting shared by its curves."""

    label: str = ""
    overrides: list[str] = field(default_factory=list)  # e.g. [users=32, scenario=paper_aperture]
    curves: list[CurveSpec] = field(default_factory=list)
    # a "sweep" panel (distance figures with a single distance, e.g. fig_hardware): x = the value of this key in
    # each curve label ("AO, b=2" -> b = 2), one line per curve family; "" = the usual throughput vs distance
    x_key: str = ""


@dataclass
class PolicySpec:
    """``method: policy`` curves: one held-out policy per (panel, curve), evaluated at every distance."""

    distance: Optional[float] = None  # the policy's own summary distance [m]; None -> the config's `distance`
    # [lo, hi] m its fresh training channels spread over (top-level `distance_range`); None -> the figure's
    # [min, max] of `distances`; [d, d] trains at d only (the former single-distance policy)
    distance_range: Optional[list[float]] = None
    overrides: list[str] = field(default_factory=list)  # the learner, e.g. [agent=sumrate, network=gnn]
    scales: dict[str, list[str]] = field(default_factory=dict)  # scale -> its budget, applied after `overrides`


@dataclass
class FigureConfig:
    """One of the paper's figures (``conf/experiment/<name>.yaml`` fills it in)."""

    name: str = MISSING
    kind: str = "distance"  # distance: throughput vs d | steps: reward vs training step | cdf: CDF of rewards
    title: str = ""
    paper_ref: str = ""  # the paper's figure label, e.g. fig:comparison
    panels: list[PanelSpec] = field(default_factory=list)
    # distance figures
    distances: list[float] = field(default_factory=list)  # classical schemes are solved at every one
    drl_distances: list[float] = field(default_factory=list)  # method=drl runs here only (empty: every distance)
    drl_method: str = "policy"  # what ${figure.drl_method} curves use: policy (one held-out policy) | drl (online)
    policy: PolicySpec = field(default_factory=PolicySpec)  # method=policy curves (every distance of `distances`)
    num_channels: int = 32  # held-out channels per distance, seed `seed + budget.eval_seed_offset` (same set for every curve)
    threshold_gbps: float = 1.0  # coverage threshold
    bootstrap: int = 1000  # resamples for the coverage CIs
    solver_options: dict[str, Any] = field(default_factory=dict)  # per scheme, as in ris_thz.evaluate
    # DRL runs (every kind)
    drl_overrides: list[str] = field(default_factory=list)  # applied to every DRL run (mode=online, ...)
    seeds: list[int] = field(default_factory=lambda: [0])  # training seeds per DRL curve (steps/cdf CI)
    scales: dict[str, list[str]] = field(default_factory=dict)  # scale -> overrides applied before the CLI's
    part: Optional[int] = None  # run only this (panel, curve) pair (flattened index): the multirun form
    notes: list[str] = field(default_factory=list)  # modelling notes copied into REPORT.md
    # kind=wideband only: bandwidths_ghz, subcarriers, distances, ref_distance, ref_bandwidth_ghz,
    # ris_elements, wideband_iters, wmmse_iters, extra_starts (ris_thz.experiments.wideband.DEFAULTS)
    wideband: dict[str, Any] = field(default_factory=dict)
    raytraced: dict[str, Any] = field(default_factory=dict)  # kind=raytraced only: start_m, stop_m, positions (ris_thz.experiments.raytraced.DEFAULTS)
    # kind=routing only: num_ris, learner, range_edges_m (ris_thz.experiments.routing.DEFAULTS)
    routing: dict[str, Any] = field(default_factory=dict)


@dataclass
class FiguresConfig(TrainConfig):
    """``python -m ris_thz.figures [only=[fig_lr]] [scale=quick] [replot=DIR] [any train override]``."""

    figure: Optional[FigureConfig] = None  # set by +experiment=<name>
    only: list[str] = field(default_factory=list)  # figure names; empty = all six
    scale: str = "quick"  # smoke | quick | paper (selects the budget preset and the figure's `scales` entry)
    replot: Optional[str] = None  # a figures dir: re-plot PNGs and REPORT.md from its CSVs, run nothing
    scenario_plots: bool = True  # a scenario top view per panel
    # worker processes computing the figures side by side (one torch thread each); 1 = one after another in
    # this process; 0 = one per CPU core this process may use
    jobs: int = 0
    scale_overrides: dict[str, list[str]] = field(default_factory=dict)  # scale -> overrides for every figure
    # true: count every part's work, measure its unit costs here, print / write the wall-time estimate
    # (estimate.csv / estimate.json), run nothing else; counts: the work counts only (ris_thz.experiments.estimate)
    estimate: Any = False


def register_configs() -> None:
    ConfigStore.instance().store(name="figures_schema", node=FiguresConfig)


register_configs()
